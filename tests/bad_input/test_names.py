"""Names that would be shown the same as another: normalised (NFKC), refused when they mix
scripts or look like a known name, at every way in (FaceDB, `eva people add|rename|import`,
a spoken or typed "learn person"); and nobody stored under such a name by an older Eva is lost."""

import sqlite3
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from stored import image_counts

from app.cli import main
from facedb import FaceDB, FaceDBError, validate_name
from facedb.store import FILE_NAME, StoredFace
from states.chart import EvaChart
from states.people import People
from tests.test_chart import feed_frames, image_folder, make_robot_with_people, say  # noqa: F401

CYRILLIC_A = "\u0410"  # А, which looks like a Latin A
MIXED = CYRILLIC_A + "nna"  # Аnna: a Cyrillic A, Latin nna
LOOKALIKE = "\u0410\u043f\u043f\u0430"  # Аппа: all Cyrillic, shown as "Anna"
CYRILLIC_ANNA = "\u0410\u043d\u043d\u0430"  # Анна: all Cyrillic, shown as "Ahha"


def crops(n, seed=0):
    rng = np.random.default_rng(seed)
    return [StoredFace(rng.integers(0, 255, (100, 100), dtype=np.uint8), "test") for _ in range(n)]


def eva(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def crop_folder(folder, n=2, seed=0):
    folder.mkdir(parents=True)
    for k, face in enumerate(crops(n, seed)):
        cv2.imwrite(str(folder / f"{k}.png"), face.image)
    return folder


@pytest.fixture
def anna(tmp_path):
    """A data directory where Anna (3 images) and Bob (2) are known."""
    data = tmp_path / "data"
    with FaceDB(data) as db:
        db.add("Anna", crops(3))
        db.add("Bob", crops(2, 1))
    return data


# -- what a name is -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "typed, name",
    [
        ("\uff21\uff2e\uff2e\uff21", "ANNA"),  # full-width letters
        ("Ce\ufb01", "Cefi"),  # the ligature fi
        ("Anna\u00a0Lee", "Anna Lee"),  # a no-break space
        ("\u01c5ana", "D\u017eana"),  # the digraph letter ǅ: D and ž
    ],
)
def test_names_are_nfkc_normalised(typed, name):
    assert validate_name(typed) == name


def test_a_superscript_digit_is_a_digit_and_refused():
    with pytest.raises(FaceDBError, match="only letters"):
        validate_name("Anna\u00b2")  # NFC kept "Anna²" as letters


@pytest.mark.parametrize(
    "name, scripts",
    [
        (MIXED, "Cyrillic and Latin"),
        ("Ann\u03b1", "Greek and Latin"),  # a Greek alpha at the end
        ("\u0410nn\u03b1", "Cyrillic, Greek and Latin"),
    ],
)
def test_a_name_mixing_scripts_is_refused_in_words(name, scripts):
    with pytest.raises(FaceDBError) as err:
        validate_name(name)
    assert str(err.value) == f"name {name!r} mixes {scripts} letters"


@pytest.mark.parametrize(
    "name",
    ["田中さくら", "佐々木ユリ", "李小龙", "김민준", "Zoë Müller", CYRILLIC_ANNA, "Hawai\u02bbi"],
)
def test_one_writing_system_is_no_mix(name):
    # Japanese writes Han with kana; ʻ (a modifier letter) belongs to no one script
    assert validate_name(name) == name


# -- refused against who is known --------------------------------------------------------------


def test_a_name_looking_like_a_known_one_is_refused_and_nothing_changes(anna):
    before = image_counts(anna)
    with FaceDB(anna) as db:
        with pytest.raises(FaceDBError) as err:
            db.add(LOOKALIKE, crops(2, 5))
        assert str(err.value) == (
            f"name {LOOKALIKE!r} looks like 'Anna', who is already known; choose another name"
        )
        with pytest.raises(FaceDBError, match="looks like 'Anna'"):
            db.rename("Bob", "\u0391\u03b7\u03b7\u03b1")  # Αηηα, all Greek
        with pytest.raises(FaceDBError, match="looks like 'Anna'"):
            db.add_many([("Carl", crops(2, 6)), (LOOKALIKE, crops(2, 7))])
        with pytest.raises(FaceDBError, match="already known"):
            db.add("\uff21nna", crops(2, 8))  # full-width Ａ: NFKC makes it Anna
    assert image_counts(anna) == before


def test_a_whole_script_name_that_does_not_look_like_a_known_one_is_accepted(anna):
    with FaceDB(anna) as db:
        db.add(CYRILLIC_ANNA, crops(2, 5))  # Анна is shown "Ahha", not "Anna"
        assert db.find(CYRILLIC_ANNA) == CYRILLIC_ANNA and db.find("anna") == "Anna"


def test_two_new_names_that_look_alike_are_refused_together(tmp_path):
    with FaceDB(tmp_path) as db:
        with pytest.raises(FaceDBError, match="look alike"):
            db.add_many([("Anna", crops(2)), (LOOKALIKE, crops(2, 1))])
        assert db.people() == []


def test_renaming_a_person_to_their_own_name_in_other_case_is_allowed(anna):
    with FaceDB(anna) as db:
        db.rename("Anna", "ANNA")
        assert db.names() == ["ANNA", "Bob"]


# -- the CLI ---------------------------------------------------------------------------------


def test_people_add_and_rename_refuse_with_exit_2_and_lose_nothing(anna, tmp_path, capsys):
    before = image_counts(anna)
    folder = crop_folder(tmp_path / "photos")
    code, out, err = eva(
        capsys, "people", "add", LOOKALIKE, "--from-dir", folder, "--cropped", "--data-dir", anna
    )
    assert (code, out) == (2, "")
    assert f"name {LOOKALIKE!r} looks like 'Anna', who is already known" in err
    code, out, err = eva(
        capsys, "people", "add", MIXED, "--from-dir", folder, "--cropped", "--data-dir", anna
    )
    assert code == 2 and f"name {MIXED!r} mixes Cyrillic and Latin letters" in err
    code, out, err = eva(capsys, "people", "rename", "Bob", LOOKALIKE, "--data-dir", anna)
    assert code == 2 and "looks like 'Anna'" in err and "Traceback" not in err
    assert image_counts(anna) == before


def test_people_import_of_a_lookalike_imports_nobody(anna, tmp_path, capsys):
    before = image_counts(anna)
    root = tmp_path / "import"
    crop_folder(root / "Carl")
    crop_folder(root / LOOKALIKE, seed=1)
    code, _, err = eva(capsys, "people", "import", root, "--data-dir", anna)
    assert code == 2 and "looks like 'Anna'" in err and "nothing imported" in err
    assert image_counts(anna) == before


# -- speech and typed commands -------------------------------------------------------------


def test_learn_person_with_a_mixed_name_is_refused_in_words(image_folder, tmp_path):  # noqa: F811
    robot = make_robot_with_people(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, f"learn person {MIXED}")
    assert feed_frames(robot, lambda: chart.state_id == "main")
    assert f"name {MIXED!r} mixes Cyrillic and Latin letters" in robot.speaker.transcript[-1]
    assert robot.people.names() == []


def test_learn_person_with_a_lookalike_name_is_refused_before_collecting(
    image_folder,  # noqa: F811
    tmp_path,
):
    robot = make_robot_with_people(image_folder, tmp_path)
    robot.people.db.add("Anna", crops(3))
    chart = EvaChart(robot)
    say(chart, f"learn person {LOOKALIKE}")
    assert feed_frames(robot, lambda: chart.state_id == "main")
    said = robot.speaker.transcript[-1]
    assert said.startswith("I cannot take that name:")
    assert "looks like 'Anna', who is already known" in said
    assert image_counts(tmp_path / "data") == [("Anna", 3)]
    say(chart, "hello")  # the session goes on
    assert robot.speaker.transcript[-1] == "Hello, I am Eva."


def test_a_spoken_name_in_another_form_is_the_known_person(tmp_path):
    with FaceDB(tmp_path) as db:
        db.add("Anna", crops(2))
        people = People(db)
        assert people.known_as("\uff41\uff4e\uff4e\uff41") == "Anna"  # ａｎｎａ
        assert people.known_as("R2D2") is None  # no name: nobody has it, no error


# -- databases of older versions -------------------------------------------------------------


def stored_by_an_older_eva(data, *names):
    """Names stored as Eva did before NFKC and scripts were checked: as typed (NFC), the
    key case-folded."""
    with FaceDB(data) as db:
        db.add("Anna", crops(3))
    raw = sqlite3.connect(Path(data) / FILE_NAME)
    with raw:
        for k, name in enumerate(names):
            person = raw.execute(
                "INSERT INTO people (name, name_key, created) VALUES (?, ?, ?)",
                (name, name.casefold(), time.time()),
            ).lastrowid
            png = cv2.imencode(".png", crops(1, 10 + k)[0].image)[1].tobytes()
            raw.execute(
                "INSERT INTO faces (person_id, png, t, source, quality) VALUES (?, ?, 0, '', 0)",
                (person, png),
            )
    raw.close()


def test_people_an_older_eva_stored_under_names_now_refused_still_work(tmp_path, capsys):
    data = tmp_path / "data"
    full_width = "\uff22ob"  # Ｂob
    stored_by_an_older_eva(data, MIXED, full_width)
    code, out, err = eva(capsys, "people", "list", "--data-dir", data)
    assert code == 0 and out.splitlines() == ["Anna\t3", f"{MIXED}\t1", f"{full_width}\t1"]
    with FaceDB(data) as db:
        assert db.find(MIXED) == MIXED and db.find("bob") == full_width
        db.add(MIXED, crops(2, 20), merge=True)  # more images of the person stored so
        assert len(db.faces(MIXED)[0]) == 3
        with pytest.raises(FaceDBError, match="already known"):
            db.add("Bob", crops(1, 21))
    folder = crop_folder(tmp_path / "photos")
    code, _, err = eva(
        capsys, "people", "add", full_width, "--from-dir", folder, "--cropped", "--merge",
        "--data-dir", data,
    )  # fmt: skip
    assert code == 0, err
    code, _, err = eva(capsys, "people", "rename", MIXED, "Anja", "--data-dir", data)
    assert code == 0, err
    code, _, err = eva(capsys, "people", "remove", "bob", "--data-dir", data)
    assert code == 0, err
    assert image_counts(data) == [("Anna", 3), ("Anja", 3)]
