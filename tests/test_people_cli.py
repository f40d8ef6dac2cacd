"""`eva people ...`: list/add/remove/rename/export/import, and one clear error for bad input."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main

ATT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "faces" / "att"


def eva(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def crops_dir(path, n=6, seed=0):
    path.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    for i in range(n):
        cv2.imwrite(str(path / f"{i}.png"), rng.integers(0, 255, (100, 100), dtype=np.uint8))
    return path


def test_add_list_rename_export_import_remove(tmp_path, capsys):
    data = str(tmp_path / "data")
    folder = crops_dir(tmp_path / "anna")
    assert (
        eva(
            capsys,
            "people",
            "add",
            "Anna",
            "--from-dir",
            str(folder),
            "--cropped",
            "--data-dir",
            data,
        )[0]
        == 0
    )
    code, out, _ = eva(capsys, "people", "list", "--json", "--data-dir", data)
    assert code == 0 and json.loads(out) == [{"name": "Anna", "images": 6}]
    assert eva(capsys, "people", "rename", "anna", "Anne", "--data-dir", data)[0] == 0
    assert (
        eva(capsys, "people", "export", "Anne", str(tmp_path / "out"), "--data-dir", data)[0] == 0
    )
    assert len(list((tmp_path / "out" / "Anne").glob("*.png"))) == 6
    assert eva(capsys, "people", "remove", "Anne", "--data-dir", data)[0] == 0
    assert eva(capsys, "people", "import", str(tmp_path / "out"), "--data-dir", data)[0] == 0
    _, out, _ = eva(capsys, "people", "list", "--json", "--data-dir", data)
    assert json.loads(out) == [{"name": "Anne", "images": 6}]


@pytest.mark.skipif(not ATT.is_dir(), reason=f"AT&T faces not found at {ATT}")
def test_add_detects_faces_in_photos(tmp_path, capsys):
    data = str(tmp_path / "data")
    code, out, err = eva(
        capsys, "people", "add", "Sam", "--from-dir", str(ATT / "s1"), "--data-dir", data
    )
    assert code == 0, err
    _, out, _ = eva(capsys, "people", "list", "--json", "--data-dir", data)
    assert json.loads(out)[0]["images"] >= 3


def test_bad_input_gets_one_clear_error_and_loses_nothing(tmp_path, capsys):
    data = str(tmp_path / "data")
    good = crops_dir(tmp_path / "good")
    eva(capsys, "people", "add", "Anna", "--from-dir", str(good), "--cropped", "--data-dir", data)
    broken = crops_dir(tmp_path / "broken", 2)
    (broken / "x.png").write_bytes(b"not a png")
    blank = tmp_path / "blank"
    blank.mkdir()
    cv2.imwrite(str(blank / "wall.png"), np.full((200, 200, 3), 120, np.uint8))
    thin = crops_dir(tmp_path / "thin", 2)
    cv2.imwrite(str(thin / "line.png"), np.zeros((1, 500), np.uint8))  # "lies outside" before
    cases = [
        (["add", "Bob", "--from-dir", str(broken), "--cropped"], "x.png: not a readable image"),
        (["add", "Bob", "--from-dir", str(thin), "--cropped"], "line.png: a 500x1 image is too"),
        (["add", "Bob", "--from-dir", str(blank)], "no face found"),
        (["add", "ANNA", "--from-dir", str(good), "--cropped"], "already known"),
        (["add", "a/b", "--from-dir", str(good), "--cropped"], "only letters"),
        (["remove", "Zed"], "not known"),
    ]
    for args, message in cases:
        code, _, err = eva(capsys, "people", *args, "--data-dir", data)
        assert code == 2 and message in err and err.count("\n") == 1, (args, err)
    _, out, _ = eva(capsys, "people", "list", "--json", "--data-dir", data)
    assert json.loads(out) == [{"name": "Anna", "images": 6}]
    db_file = Path(data) / "faces.sqlite3"
    db_file.write_bytes(b"garbage" * 100)
    code, _, err = eva(capsys, "people", "list", "--data-dir", data)
    assert code == 2 and "damaged" in err and db_file.read_bytes() == b"garbage" * 100


def test_merge_adds_images_to_a_known_person_only_when_asked(tmp_path, capsys):
    data = str(tmp_path / "data")
    good = str(crops_dir(tmp_path / "good"))
    eva(capsys, "people", "add", "Anna", "--from-dir", good, "--cropped", "--data-dir", data)
    code, _, err = eva(
        capsys, "people", "add", "anna", "--from-dir", good, "--cropped", "--data-dir", data
    )
    assert code == 2 and "--merge" in err
    code, out, _ = eva(
        capsys,
        "people",
        "add",
        "anna",
        "--from-dir",
        good,
        "--cropped",
        "--merge",
        "--data-dir",
        data,
    )
    assert code == 0 and "Anna" in out
    _, out, _ = eva(capsys, "people", "list", "--json", "--data-dir", data)
    assert json.loads(out) == [{"name": "Anna", "images": 12}]


def test_add_names_the_images_it_left_out_for_having_no_face(tmp_path, capsys):
    from skimage import data as samples

    folder = tmp_path / "photos"
    folder.mkdir()
    cv2.imwrite(str(folder / "astronaut.png"), cv2.cvtColor(samples.astronaut(), cv2.COLOR_RGB2BGR))
    noise = np.random.default_rng(3).integers(0, 255, (200, 200), dtype=np.uint8)
    cv2.imwrite(str(folder / "noise.png"), noise)
    code, out, err = eva(
        capsys, "people", "add", "Eileen", "--from-dir", str(folder), "--data-dir", str(tmp_path)
    )
    assert code == 0 and "added 1 images to Eileen" in out
    assert "left out 1 images with no face found: noise.png" in err and "--cropped" in err
