"""The data directory and session recordings are the user's alone: after real commands and
a real session, every folder under them is 0700 and every file 0600, with a umask that
would let others read (022), and folders an older Eva left open are tightened."""

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from eva_cli import run_eva

from app.cli import main
from app.paths import data_dir, write_private


@pytest.fixture
def open_umask():
    """The common umask 022 (new files 0644, folders 0755), in this process and its children."""
    old = os.umask(0o022)
    yield
    os.umask(old)


def modes(root):
    """Every folder and file under `root` (itself included, links not followed) and its mode."""
    found = {".": stat.S_IMODE(Path(root).lstat().st_mode)}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder) / name
            found[str(path.relative_to(root))] = stat.S_IMODE(path.lstat().st_mode)
    return found


def assert_private(root):
    found = modes(root)
    wrong = {
        name: oct(mode)
        for name, mode in found.items()
        if mode != (0o700 if (Path(root) / name).is_dir() else 0o600)
    }
    assert not wrong, f"not private: {wrong}"
    return found


def train(mesh_dir, data):
    argv = ["objects", "train", mesh_dir, "--views", "4", "--stretch", "1", "--data-dir", data]
    assert main([str(a) for a in argv]) == 0


def crop_folder(folder, n=3):
    folder.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for k in range(n):
        cv2.imwrite(str(folder / f"{k}.png"), rng.integers(0, 255, (100, 100), np.uint8))
    return folder


def test_objects_train_and_people_commands_leave_only_private_files(
    mesh_dir, tmp_path, open_umask, capsys
):
    data = tmp_path / "data"
    train(mesh_dir, data)
    photos = crop_folder(tmp_path / "photos")
    for argv in (
        ["people", "add", "Anna", "--from-dir", photos, "--cropped"],
        ["people", "rename", "Anna", "Anja"],
        ["people", "list"],
    ):
        assert main([str(a) for a in [*argv, "--data-dir", data]]) == 0, capsys.readouterr().err
    found = assert_private(data)
    assert {"objects", "objects/model.skops", "faces.sqlite3"} <= set(found)


def test_a_short_session_leaves_only_private_files(mesh_dir, tmp_path, open_umask):
    data = tmp_path / "data"
    train(mesh_dir, data)  # the session's model, so it does not train the built-in one
    config = tmp_path / "eva.toml"
    config.write_text('[speaker]\nkind = "transcript"\n[faces]\nimages_per_person = 3\n')
    commands = tmp_path / "commands.txt"
    commands.write_text("0.5 learn person Anna\n6 what is this\n9 goodbye\n")
    recording = tmp_path / "recording"  # outside the data directory, and still video of people
    result = run_eva(
        "run", "--sim", "--commands", commands, "--config", config, "--data-dir", data,
        "--record", recording,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "Eva: Goodbye!" in result.stdout
    found = assert_private(data)
    assert {"objects/model.skops", "faces.sqlite3"} <= set(found)
    kept = assert_private(recording)
    assert {"session.json", "events.jsonl", "frames", "depth"} <= set(kept)
    assert any(name.startswith("frames/") for name in kept)
    assert any(name.startswith("depth/") for name in kept)


def test_folders_and_models_an_older_eva_left_open_are_tightened(mesh_dir, tmp_path):
    data = tmp_path / "data"
    train(mesh_dir, data)
    for path, mode in ((data, 0o755), (data / "objects", 0o755)):
        path.chmod(mode)
    (data / "objects" / "model.skops").chmod(0o644)
    shutil.copy(data / "objects" / "model.skops", data / "objects" / "default.skops")
    assert data_dir(data) == data and modes(data)["."] == 0o700
    from app.object_models import load_object_model

    load_object_model("", data)  # as `eva objects classify` and a session load it
    assert_private(data)


def test_a_model_save_never_writes_through_a_planted_link(mesh_dir, tmp_path):
    data = tmp_path / "data"
    train(mesh_dir, data)
    model = data / "objects" / "model.skops"
    victim = tmp_path / "victim.txt"
    victim.write_text("not Eva's")
    (data / "objects" / "model.skops.partial").symlink_to(victim)
    write_private(model, b"new model")
    assert victim.read_text() == "not Eva's"
    assert model.read_bytes() == b"new model" and stat.S_IMODE(model.stat().st_mode) == 0o600
    assert not (data / "objects" / "model.skops.partial").exists()


def test_eval_objects_keeps_its_views_in_the_users_cache_not_in_shared_tmp(mesh_dir, tmp_path):
    # a fixed folder in /tmp could be made beforehand by another account, which would then
    # read the descriptors or plant its own under the keys Eva looks up
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    argv = ["eval", "objects", "--meshes", mesh_dir, "--views", "2", "--stretch", "1"]
    result = subprocess.run(
        [sys.executable, "-m", "app.cli", *map(str, argv), "--split", "instances"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert len(list((tmp_path / "cache" / "eva" / "object_views").glob("*.npz"))) == 4
