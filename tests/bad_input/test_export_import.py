"""Crafted folders for `eva people export|import`: each is refused or handled with one clear
message and a non-zero exit, and nothing already there is lost (files, database, people)."""

import hashlib
import json
import os
import resource
import signal
import stat
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from stored import database

from app.cli import main
from facedb import FaceDB
from facedb.store import StoredFace

REPO = Path(__file__).resolve().parents[2]


def eva(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def noise(n, size=100, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 255, (size, size), dtype=np.uint8) for _ in range(n)]


def enrolled(data, name="Anna", n=3, size=100):
    """A data directory with `name` enrolled from `n` noise crops; the crops."""
    images = noise(n, size)
    with FaceDB(data) as db:
        db.add(name, [StoredFace(image, "test") for image in images])
    return images


def tree(folder):
    """Every entry under `folder`, not following links: its content hash or link target."""
    entries = {}
    for path in sorted(Path(folder).rglob("*")):
        key = str(path.relative_to(folder))
        if path.is_symlink():
            entries[key] = "link to " + os.readlink(path)
        elif path.is_dir():
            entries[key] = "folder"
        else:
            entries[key] = hashlib.sha256(path.read_bytes()).hexdigest()
    return entries


def people(capsys, data):
    code, out, _ = eva(capsys, "people", "list", "--json", "--data-dir", data)
    assert code == 0
    return json.loads(out)


def exported(folder):
    return [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in sorted(Path(folder).iterdir())]


# -- export ------------------------------------------------------------------------------


def test_export_refuses_a_folder_with_files_in_it_and_force_replaces_it_whole(tmp_path, capsys):
    data, out = tmp_path / "data", tmp_path / "out"
    images = enrolled(data)
    (out / "Anna").mkdir(parents=True)
    (out / "Anna" / "0000.png").write_bytes(b"my own picture")
    (out / "Anna" / "notes.txt").write_text("keep me")
    before = tree(out)
    code, _, err = eva(capsys, "people", "export", "anna", out, "--data-dir", data)
    assert code == 2 and "not empty" in err and "--force" in err and str(out / "Anna") in err
    assert tree(out) == before
    code, stdout, err = eva(capsys, "people", "export", "anna", out, "--force", "--data-dir", data)
    assert code == 0, err
    assert "wrote 3 images of Anna" in stdout
    assert os.listdir(out) == ["Anna"]  # neither the old folder nor a temporary one is left
    assert sorted(os.listdir(out / "Anna")) == ["0000.png", "0001.png", "0002.png"]
    assert all(np.array_equal(a, b) for a, b in zip(exported(out / "Anna"), images, strict=True))


def test_export_into_an_empty_folder_needs_no_force(tmp_path, capsys):
    data, out = tmp_path / "data", tmp_path / "out"
    enrolled(data, n=2)
    (out / "Anna").mkdir(parents=True)
    code, _, err = eva(capsys, "people", "export", "Anna", out, "--data-dir", data)
    assert code == 0, err
    assert sorted(os.listdir(out / "Anna")) == ["0000.png", "0001.png"]


def export_with_file_size_limit(data, out, *more, limit=40_000):
    """`eva people export Anna OUT` in a child whose files may not grow past `limit` bytes
    (RLIMIT_FSIZE binds root too), so writing a crop fails as on a full disk."""

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a failed write, not a killed process
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))

    command = [sys.executable, "-m", "app.cli", "people", "export", "Anna", str(out), *more]
    return subprocess.run(
        [*command, "--data-dir", str(data)],
        capture_output=True,
        text=True,
        cwd=REPO,
        preexec_fn=limited,
        timeout=120,
    )


def test_export_that_cannot_write_a_crop_fails_naming_it_and_leaves_nothing(tmp_path):
    data, out = tmp_path / "data", tmp_path / "out"
    enrolled(data, size=256)  # a 256x256 noise PNG is over 60 kB, past the 40 kB limit
    out.mkdir()
    done = export_with_file_size_limit(data, out)
    assert done.returncode == 2, done.stderr
    assert "wrote" not in done.stdout
    assert "0000.png" in done.stderr and "cannot write" in done.stderr, done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert os.listdir(out) == []


def test_a_forced_export_that_fails_keeps_the_old_folder(tmp_path):
    data, out = tmp_path / "data", tmp_path / "out"
    enrolled(data, size=256)
    (out / "Anna").mkdir(parents=True)
    (out / "Anna" / "0000.png").write_bytes(b"an earlier export")
    (out / "Anna" / "0007.png").write_bytes(b"another")
    before = tree(out)
    done = export_with_file_size_limit(data, out, "--force")
    assert done.returncode == 2 and "0000.png" in done.stderr, done.stderr
    assert tree(out) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_export_into_a_read_only_folder_fails_naming_it(tmp_path, capsys):
    data, out = tmp_path / "data", tmp_path / "out"
    enrolled(data)
    out.mkdir()
    out.chmod(0o500)
    try:
        code, stdout, err = eva(capsys, "people", "export", "Anna", out, "--data-dir", data)
    finally:
        out.chmod(0o700)
    assert code == 2 and str(out) in err and "wrote" not in stdout
    assert os.listdir(out) == []


def test_export_never_follows_a_symlink(tmp_path, capsys):
    data, out, victim = tmp_path / "data", tmp_path / "out", tmp_path / "victim"
    enrolled(data)
    victim.mkdir()
    (victim / "0000.png").write_bytes(b"precious")
    (victim / "0001.png").write_bytes(b"precious too")
    out.mkdir()
    (out / "Anna").symlink_to(victim)
    watched = {"victim": tree(victim), "out": tree(out)}
    for force in ([], ["--force"]):
        code, _, err = eva(capsys, "people", "export", "Anna", out, *force, "--data-dir", data)
        assert code == 2 and "symbolic link" in err and str(out / "Anna") in err, err
        assert {"victim": tree(victim), "out": tree(out)} == watched
    # A link planted inside the folder is replaced with the folder, never written through.
    (out / "Anna").unlink()
    (out / "Anna").mkdir()
    (out / "Anna" / "0000.png").symlink_to(victim / "0000.png")
    code, _, err = eva(capsys, "people", "export", "Anna", out, "--data-dir", data)
    assert code == 2 and "not empty" in err
    code, _, err = eva(capsys, "people", "export", "Anna", out, "--force", "--data-dir", data)
    assert code == 0, err
    assert tree(victim) == watched["victim"]
    assert not (out / "Anna" / "0000.png").is_symlink()
    assert len(exported(out / "Anna")) == 3


def test_exported_crops_are_private(tmp_path, capsys):
    data, out = tmp_path / "data", tmp_path / "out"
    enrolled(data)
    old_umask = os.umask(0o022)  # the usual umask, which made them 0644
    try:
        code, _, err = eva(capsys, "people", "export", "Anna", out / "new", "--data-dir", data)
    finally:
        os.umask(old_umask)
    assert code == 0, err
    folder = out / "new" / "Anna"
    assert stat.S_IMODE((out / "new").stat().st_mode) == 0o700
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    modes = {stat.S_IMODE(p.stat().st_mode) for p in folder.iterdir()}
    assert modes == {0o600}


# -- import ------------------------------------------------------------------------------


def person_folder(root, name, n=2, seed=1):
    folder = root / name
    folder.mkdir(parents=True)
    for i, image in enumerate(noise(n, seed=seed)):
        cv2.imwrite(str(folder / f"{i}.png"), image)
    return folder


@pytest.mark.parametrize(
    "make, why",
    [
        (lambda root: person_folder(root, "bob"), ["'Bob' and 'bob' are the same name"]),
        (lambda root: person_folder(root, "anna"), ["anna", "'Anna' is already known"]),
        (lambda root: person_folder(root, "R2D2"), ["R2D2", "only letters"]),
        (
            lambda root: (person_folder(root, "Dora") / "9.png").write_bytes(b"not a png"),
            ["9.png: not a readable image"],
        ),
        (lambda root: (root / "Empty").mkdir(), ["Empty: no image files"]),
    ],
    ids=["case-twins", "case-of-known", "bad-name", "broken-image", "no-images"],
)
def test_import_adds_everyone_or_nobody(tmp_path, capsys, make, why):
    data, root = tmp_path / "data", tmp_path / "incoming"
    enrolled(data)
    person_folder(root, "Bob")
    person_folder(root, "Carl", seed=2)
    make(root)
    before_files, before_db = tree(root), database(data)
    code, stdout, err = eva(capsys, "people", "import", root, "--data-dir", data)
    assert code == 2 and all(w in err for w in why), err
    assert "nothing imported" in err and err.count("\n") == 1, err
    assert "imported" not in stdout
    assert database(data) == before_db and tree(root) == before_files
    assert people(capsys, data) == [{"name": "Anna", "images": 3}]


def test_import_of_good_folders_adds_them_all(tmp_path, capsys):
    data, root = tmp_path / "data", tmp_path / "incoming"
    enrolled(data)
    person_folder(root, "Bob")
    person_folder(root, "Zoë Müller", n=3)
    code, stdout, err = eva(capsys, "people", "import", root, "--data-dir", data)
    assert code == 0, err
    assert "imported Bob: 2 images" in stdout and "imported Zoë Müller: 3 images" in stdout
    assert people(capsys, data) == [
        {"name": "Anna", "images": 3},
        {"name": "Bob", "images": 2},
        {"name": "Zoë Müller", "images": 3},
    ]
