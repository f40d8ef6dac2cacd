"""People, their face crops and the trained model's metadata in one SQLite file.

Every change is one transaction, so a crash or a kill -9 at any moment leaves a
person wholly there or wholly absent (SQLite's WAL journal guarantees it). The
directory is private to the user (0700) and the files 0600. A file that is not
a sound database is reported and left as it is, never replaced.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from facedb.names import FaceDBError, checked_name, key, skeleton, validate_name

if TYPE_CHECKING:  # imported where images are coded: `eva people list` needs neither
    import numpy as np

log = logging.getLogger(__name__)

FILE_NAME = "faces.sqlite3"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS people (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    name_key TEXT NOT NULL UNIQUE,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS faces (
    id INTEGER PRIMARY KEY,
    person_id INTEGER NOT NULL REFERENCES people(id) ON DELETE CASCADE,
    png BLOB NOT NULL,
    t REAL NOT NULL,
    source TEXT NOT NULL,
    quality REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS faces_person ON faces(person_id);
CREATE TABLE IF NOT EXISTS model (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


@functools.cache
def _schema_columns() -> dict[str, set[str]]:
    """Each table of _SCHEMA and its columns, read from the schema itself."""
    with contextlib.closing(sqlite3.connect(":memory:")) as db:
        db.executescript(_SCHEMA)
        tables = [row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        return {t: {row[1] for row in db.execute(f"PRAGMA table_info({t})")} for t in tables}


@dataclass(frozen=True)
class PersonInfo:
    name: str
    images: int


@dataclass(frozen=True)
class StoredFace:
    """One face crop to store: the grey image, where it came from and how good it is."""

    image: np.ndarray
    source: str = ""
    quality: float = 0.0
    t: float = 0.0  # capture time (seconds since the epoch); 0: now


def _key(name: str) -> str:
    """The name_key column: the name case-folded (a unique index; older versions' rule)."""
    return name.casefold()


class FaceDB:
    """The database in `directory` (created 0700); use as a context manager or close()."""

    def __init__(self, directory: str | os.PathLike[str]):
        self.directory = Path(directory)
        self.path = self.directory / FILE_NAME
        self.directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        old_umask = os.umask(0o077)  # the -wal and -shm files are created 0600 too
        try:
            existed = self.path.exists()
            try:
                # The chart's activities run in their own threads; the lock serialises them.
                self._db = sqlite3.connect(
                    self.path, isolation_level=None, timeout=10.0, check_same_thread=False
                )
            except sqlite3.Error as err:  # a folder, or a link to nowhere, at its path
                raise FaceDBError(
                    f"face database {self.path} cannot be opened ({err}): it is no file; "
                    "it was left untouched: move it away to start with an empty database"
                ) from None
            self._lock = threading.RLock()
            try:
                if existed:  # before anything is written to it
                    self._check()
                    self._check_tables()
                self._db.execute("PRAGMA foreign_keys = ON")
                self._db.execute("PRAGMA journal_mode = WAL")
                self._db.execute("PRAGMA synchronous = FULL")
                self._db.executescript(_SCHEMA)
            except sqlite3.DatabaseError as err:
                self._db.close()
                raise self._damaged(err) from None
        finally:
            os.umask(old_umask)
        for path in (self.path, Path(f"{self.path}-wal"), Path(f"{self.path}-shm")):
            if path.exists():
                path.chmod(0o600)

    def _check(self) -> None:
        result = self._db.execute("PRAGMA quick_check").fetchone()[0]
        if result != "ok":
            raise sqlite3.DatabaseError(result)

    def _check_tables(self) -> None:
        """Another program's SQLite file at this path has tables of the same names but
        not Eva's columns: every query would fail on it, one by one."""
        for table, columns in _schema_columns().items():
            have = {row[1] for row in self._db.execute(f"PRAGMA table_info({table})")}
            if have and not columns <= have:  # a table it lacks is made by the schema
                missing = ", ".join(sorted(columns - have))
                raise sqlite3.DatabaseError(f"table {table} lacks Eva's columns {missing}")

    def _damaged(self, err: Exception) -> FaceDBError:
        return FaceDBError(
            f"face database {self.path} is damaged ({err}); it was left untouched: "
            "move it away to start with an empty database, or restore a backup"
        )

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> FaceDB:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- reading ------------------------------------------------------------------------

    def people(self) -> list[PersonInfo]:
        rows = self._read(
            "SELECT p.name, COUNT(f.id) FROM people p LEFT JOIN faces f ON f.person_id = p.id "
            "GROUP BY p.id ORDER BY p.name_key"
        )
        return [PersonInfo(name, n) for name, n in rows]

    def _read(self, query: str, args: tuple = ()) -> list[tuple]:
        with self._lock:
            return self._db.execute(query, args).fetchall()

    def names(self) -> list[str]:
        return [p.name for p in self.people()]

    def find(self, name: str) -> str | None:
        """The stored spelling of `name` (case and compatibility forms ignored), or None.

        Any stored name is found, also one a new person could no longer be given.
        """
        with self._lock:
            found = _stored(self._db, name)
        return found[1] if found else None

    def new_name(self, name: str) -> str:
        """`name` as a new person's name; FaceDBError if it is no name, is known or looks
        like a known one (so a caller can ask before collecting faces)."""
        with self._lock:
            found = _stored(self._db, name)
            if found:
                raise FaceDBError(f"{name!r}: person {found[1]!r} is already known")
            return _new_name(self._db, name)

    def faces(self, name: str | None = None) -> tuple[list[np.ndarray], list[str]]:
        """Every stored crop (of one person, or of all) and whose it is."""
        import cv2
        import numpy as np

        query = "SELECT f.id, p.name, f.png FROM faces f JOIN people p ON p.id = f.person_id"
        args: tuple = ()
        if name is not None:
            query += " WHERE p.id = ?"
            args = (self._existing(name)[0],)
        images, names, unreadable = [], [], []
        for face_id, person, png in self._read(query + " ORDER BY f.id", args):
            image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
            if image is None or image.size == 0:
                unreadable.append(f"{face_id} ({person})")
                continue
            images.append(image)
            names.append(person)
        if unreadable:
            log.warning(
                "face database %s: crop %s cannot be decoded and is left out; the rest "
                "are used (remove and learn that person again to replace it)",
                self.path,
                ", ".join(unreadable),
            )
        return images, names

    def model_info(self) -> dict:
        return {k: json.loads(v) for k, v in self._read("SELECT key, value FROM model")}

    # -- changing (each call one transaction) -----------------------------------------------

    def add(
        self,
        name: str,
        faces: Iterable[StoredFace],
        merge: bool = False,
        model: dict | None = None,
    ) -> PersonInfo:
        """Store a new person (or, with merge, more crops of one) and the model's metadata.

        A new person's name must pass `validate_name` and look like nobody known.
        """
        name, encoded = self._encoded(checked_name(name, "NFC"), faces)
        with self._transaction() as db:
            name = self._insert(db, name, encoded, merge)
            self._set_model(db, model)
        return next(p for p in self.people() if p.name == name)

    def add_many(self, people: Iterable[tuple[str, Iterable[StoredFace]]]) -> list[PersonInfo]:
        """Store several new people in one transaction: all of them or, on any error, none.

        Two names of the batch that are the same (case ignored) or look alike are refused
        before anything is written, as is a name already known or looking like one.
        """
        batch = [self._encoded(validate_name(name), faces) for name, faces in people]
        for k, (name, _) in enumerate(batch):
            for other, _ in batch[:k]:
                if key(other) == key(name):
                    raise FaceDBError(f"{other!r} and {name!r} are the same name (case is ignored)")
                if skeleton(other) == skeleton(name):
                    raise FaceDBError(f"{other!r} and {name!r} look alike; choose another name")
        with self._transaction() as db:
            for name, encoded in batch:
                self._insert(db, name, encoded, merge=False)
        stored = {p.name: p for p in self.people()}
        return [stored[name] for name, _ in batch]

    @staticmethod
    def _encoded(name: str, faces: Iterable[StoredFace]) -> tuple[str, list[tuple]]:
        """The crops as rows, coded before a transaction holds the lock."""
        encoded = [(_png(f.image), f.t or time.time(), f.source, float(f.quality)) for f in faces]
        if not encoded:
            raise FaceDBError(f"person {name!r}: no face images to store")
        return name, encoded

    @staticmethod
    def _insert(db: sqlite3.Connection, name: str, encoded: list[tuple], merge: bool) -> str:
        """Insert within the caller's transaction; the stored spelling of the name."""
        found = _stored(db, name)
        if found and not merge:
            raise FaceDBError(f"{name!r}: person {found[1]!r} is already known (use another name)")
        if found:
            person_id, name = found
        else:
            name = _new_name(db, name)
            person_id = db.execute(
                "INSERT INTO people (name, name_key, created) VALUES (?, ?, ?)",
                (name, _key(name), time.time()),
            ).lastrowid
        db.executemany(
            "INSERT INTO faces (person_id, png, t, source, quality) VALUES (?, ?, ?, ?, ?)",
            [(person_id, *e) for e in encoded],
        )
        return name

    def remove(self, name: str, model: dict | None = None) -> None:
        with self._transaction() as db:
            db.execute("DELETE FROM people WHERE id = ?", (self._existing(name)[0],))
            self._set_model(db, model)

    def rename(self, old: str, new: str) -> None:
        """Give a known person a new name, which must be one a new person could have."""
        (person_id, old), new = self._existing(old), validate_name(new)
        with self._transaction() as db:
            taken = _stored(db, new)
            if taken is not None and taken[0] != person_id:
                raise FaceDBError(f"cannot rename {old!r}: {taken[1]!r} is already known")
            _new_name(db, new, but=person_id)
            db.execute(
                "UPDATE people SET name = ?, name_key = ? WHERE id = ?",
                (new, _key(new), person_id),
            )

    def set_model(self, model: dict) -> None:
        with self._transaction() as db:
            self._set_model(db, model)

    @staticmethod
    def _set_model(db: sqlite3.Connection, model: dict | None) -> None:
        if model:
            db.executemany(
                "INSERT OR REPLACE INTO model (key, value) VALUES (?, ?)",
                [(k, json.dumps(v)) for k, v in model.items()],
            )

    def _existing(self, name: str) -> tuple[int, str]:
        with self._lock:
            found = _stored(self._db, name)
        if found is None:
            raise FaceDBError(
                f"person {name!r} is not known (known: {', '.join(self.names()) or 'nobody'})"
            )
        return found

    def _transaction(self):
        return _Transaction(self._db, self._lock)


def _stored(db: sqlite3.Connection, name: str) -> tuple[int, str] | None:
    """(id, stored name) of the person called `name`: the same letters ignoring case first,
    else the same name ignoring compatibility forms too (older versions stored names NFC,
    so a full-width "Ａnna" may be stored as it was typed)."""
    name = checked_name(name, "NFC")
    rows = db.execute("SELECT id, name FROM people").fetchall()
    return next((r for r in rows if _key(r[1]) == _key(name)), None) or next(
        (r for r in rows if key(r[1]) == key(name)), None
    )


def _new_name(db: sqlite3.Connection, name: str, but: int | None = None) -> str:
    """`name` as a new person's name: valid, and looking like nobody known (but person `but`)."""
    name = validate_name(name)
    for person_id, known in db.execute("SELECT id, name FROM people"):
        if person_id != but and skeleton(known) == skeleton(name):
            raise FaceDBError(
                f"name {name!r} looks like {known!r}, who is already known; choose another name"
            )
    return name


class _Transaction:
    """BEGIN IMMEDIATE ... COMMIT, or ROLLBACK on any error."""

    def __init__(self, db: sqlite3.Connection, lock: threading.RLock):
        self.db = db
        self.lock = lock

    def __enter__(self) -> sqlite3.Connection:
        self.lock.acquire()
        self.db.execute("BEGIN IMMEDIATE")
        return self.db

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.db.execute("ROLLBACK" if exc_type else "COMMIT")
        finally:
            self.lock.release()


def _png(image: np.ndarray) -> bytes:
    import cv2
    import numpy as np

    if image.ndim != 2 or image.dtype != np.uint8:
        raise FaceDBError(f"face image must be a uint8 grey image, got {image.shape} {image.dtype}")
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise FaceDBError("face image could not be encoded as PNG")
    return buf.tobytes()
