"""The face database: names, permissions, one transaction per person, damage reported, kill -9."""

import os
import random
import signal
import sqlite3
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

from facedb import FaceDB, FaceDBError, validate_name
from facedb.store import FILE_NAME, StoredFace


def faces(n, seed=0):
    rng = np.random.default_rng(seed)
    return [StoredFace(rng.integers(0, 255, (100, 100), dtype=np.uint8), "test") for _ in range(n)]


@pytest.mark.parametrize("name", ["Anna", "Jean-Luc", "O'Brien", "Zoë Müller", "李小龙", "a" * 40])
def test_names_of_letters_spaces_hyphens_apostrophes_are_accepted(name):
    assert validate_name(name) == name


@pytest.mark.parametrize(
    "name, why",
    [
        ("", "at least one letter"),
        ("a/b", "only letters"),
        ("..", "only letters"),
        ("Ann\n", "control"),
        ("R2D2", "only letters"),
        ("a" * 41, "longer than 40"),
    ],
)
def test_other_names_get_a_clear_error(name, why):
    with pytest.raises(FaceDBError, match=why):
        validate_name(name)


def test_directory_is_private_and_files_0600(tmp_path):
    with FaceDB(tmp_path / "data") as db:
        db.add("Anna", faces(2))
    assert stat.S_IMODE((tmp_path / "data").stat().st_mode) == 0o700
    for f in (tmp_path / "data").iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o600, f


def test_people_crops_and_model_round_trip(tmp_path):
    stored = faces(3)
    with FaceDB(tmp_path) as db:
        db.add("Anna", stored, model={"method": "lbph"})
        db.add("Bob", faces(2, 1))
    with FaceDB(tmp_path) as db:
        assert [(p.name, p.images) for p in db.people()] == [("Anna", 3), ("Bob", 2)]
        images, names = db.faces("anna")
        assert names == ["Anna"] * 3 and all(
            np.array_equal(a, b.image) for a, b in zip(images, stored, strict=True)
        )
        assert db.model_info() == {"method": "lbph"}


def test_names_are_unique_ignoring_case_and_duplicates_change_nothing(tmp_path):
    with FaceDB(tmp_path) as db:
        db.add("Anna", faces(2))
        with pytest.raises(FaceDBError, match="already known"):
            db.add("ANNA", faces(5))
        assert [(p.name, p.images) for p in db.people()] == [("Anna", 2)]
        db.add("anna", faces(1), merge=True)
        assert [(p.name, p.images) for p in db.people()] == [("Anna", 3)]


@pytest.mark.parametrize(
    "second, why",
    [
        (("BOB", faces(1)), "'Bob' and 'BOB' are the same name"),
        (("anna", faces(1)), "person 'Anna' is already known"),  # Bob is rolled back
        (("R2D2", faces(1)), "only letters"),
        (("Carl", []), "no face images"),
    ],
)
def test_add_many_stores_the_whole_batch_or_nobody(tmp_path, second, why):
    with FaceDB(tmp_path) as db:
        db.add("Anna", faces(2))
        with pytest.raises(FaceDBError, match=why):
            db.add_many([("Bob", faces(1)), second])
        assert [(p.name, p.images) for p in db.people()] == [("Anna", 2)]
        added = db.add_many([("Bob", faces(1)), ("Carl", faces(2))])
        assert [(p.name, p.images) for p in added] == [("Bob", 1), ("Carl", 2)]


def test_rename_and_remove(tmp_path):
    with FaceDB(tmp_path) as db:
        db.add("Anna", faces(1))
        db.add("Bob", faces(1))
        with pytest.raises(FaceDBError, match="already known"):
            db.rename("Anna", "bob")
        db.rename("Anna", "Anne")
        db.remove("bob")
        assert db.names() == ["Anne"]
        assert db.faces()[1] == ["Anne"]
        with pytest.raises(FaceDBError, match="not known"):
            db.remove("Zed")


def test_a_damaged_file_is_reported_and_left_untouched(tmp_path):
    path = tmp_path / FILE_NAME
    junk = b"this is not an sqlite database\n" * 200
    path.write_bytes(junk)
    with pytest.raises(FaceDBError, match="damaged.*left untouched"):
        FaceDB(tmp_path)
    assert path.read_bytes() == junk


def test_a_folder_at_the_databases_path_is_named_not_a_traceback(tmp_path):
    (tmp_path / FILE_NAME).mkdir()
    with pytest.raises(FaceDBError, match="cannot be opened .*no file.*left untouched"):
        FaceDB(tmp_path)
    assert (tmp_path / FILE_NAME).is_dir()


def test_another_programs_database_is_reported_and_left_untouched(tmp_path):
    """Tables named as Eva's, other columns: every query failed on its own, unexplained."""
    path = tmp_path / FILE_NAME
    with sqlite3.connect(path) as other:
        other.execute("CREATE TABLE people (id INTEGER PRIMARY KEY, nickname TEXT)")
        other.execute("INSERT INTO people (nickname) VALUES ('x')")
    other.close()
    before = path.read_bytes()
    with pytest.raises(FaceDBError, match="table people lacks Eva's columns.*left untouched"):
        FaceDB(tmp_path)
    assert path.read_bytes() == before


def test_a_crop_that_does_not_decode_is_left_out_by_name_and_the_rest_are_read(tmp_path, caplog):
    with FaceDB(tmp_path) as db:
        db.add("Anna", faces(3))
    with sqlite3.connect(tmp_path / FILE_NAME) as raw:
        raw.execute("UPDATE faces SET png = x'0011' WHERE id = 2")
    raw.close()
    with FaceDB(tmp_path) as db:
        images, names = db.faces("Anna")
    assert len(images) == 2 and names == ["Anna", "Anna"]
    assert "crop 2 (Anna) cannot be decoded" in caplog.text


def test_a_database_with_a_corrupted_page_is_reported(tmp_path):
    with FaceDB(tmp_path) as db:
        for i in range(5):
            db.add(f"Person {'abcde'[i]}", faces(10, i))
    path = tmp_path / FILE_NAME
    data = bytearray(path.read_bytes())
    data[4096 * 3 : 4096 * 3 + 200] = b"\xff" * 200
    path.write_bytes(bytes(data))
    with pytest.raises(FaceDBError, match="damaged"):
        FaceDB(tmp_path)


def test_sigkill_of_eva_people_add_at_random_moments_leaves_whole_people_or_none(tmp_path):
    import cv2

    photos = tmp_path / "crops"
    photos.mkdir()
    for i, face in enumerate(faces(30, 3)):
        cv2.imwrite(str(photos / f"{i:02d}.png"), face.image)
    data = tmp_path / "data"
    with FaceDB(data) as db:
        db.add("Earlier", faces(4))
        before = db.faces("Earlier")[0]

    def add(name):
        command = [sys.executable, "-m", "app.cli", "people", "add", name, "--cropped"]
        command += ["--from-dir", str(photos), "--data-dir", str(data)]
        return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    started = time.monotonic()
    assert add("Whole Run").wait() == 0
    whole = time.monotonic() - started  # kill moments spread over one whole run
    rng = random.Random(7)
    outcomes = []
    for i in range(20):
        name = f"Person {'abcdefghijklmnopqrst'[i]}"
        proc = add(name)
        time.sleep(rng.uniform(0.0, whole))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        raw = sqlite3.connect(data / FILE_NAME)
        assert raw.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        raw.close()
        with FaceDB(data) as db:
            counts = {p.name: p.images for p in db.people()}
            assert counts.get(name, 30) == 30  # wholly there or wholly absent
            outcomes.append(name in counts)
            earlier, _ = db.faces("Earlier")
            assert len(earlier) == 4 and all(
                np.array_equal(a, b) for a, b in zip(earlier, before, strict=True)
            )
            assert counts["Whole Run"] == 30
    assert not all(outcomes)  # kills did land before the commit
