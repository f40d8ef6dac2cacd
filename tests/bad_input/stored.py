"""What the face database holds, read past Eva's own code, after SQLite's integrity check:
what bad-input tests compare before and after a refusal to show that nothing was lost."""

import sqlite3
from pathlib import Path

from facedb.store import FILE_NAME


def _checked(data, sql: str) -> list[tuple]:
    raw = sqlite3.connect(Path(data) / FILE_NAME)
    try:
        assert raw.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        return raw.execute(sql).fetchall()
    finally:
        raw.close()


def database(data) -> list[tuple]:
    """Every stored crop and whose it is: (name, png) in the order they were stored."""
    return _checked(
        data, "SELECT p.name, f.png FROM people p JOIN faces f ON f.person_id = p.id ORDER BY f.id"
    )


def image_counts(data) -> list[tuple]:
    """Everyone stored, people without crops too, and their number of crops."""
    return _checked(
        data,
        "SELECT p.name, COUNT(f.id) FROM people p LEFT JOIN faces f ON f.person_id = p.id "
        "GROUP BY p.id ORDER BY p.id",
    )
