"""The data directory: flag over environment over XDG, created private."""

import stat

import pytest

from app.paths import data_dir


def test_flag_beats_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("EVA_DATA_DIR", str(tmp_path / "env"))
    assert data_dir(tmp_path / "flag") == tmp_path / "flag"
    assert data_dir() == tmp_path / "env"


def test_xdg_default_is_created_0700(tmp_path, monkeypatch):
    monkeypatch.delenv("EVA_DATA_DIR", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    path = data_dir()
    assert path == tmp_path / "xdg" / "eva"
    assert stat.S_IMODE(path.stat().st_mode) == 0o700


def test_a_file_in_the_way_is_an_error(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(NotADirectoryError, match="is a file"):
        data_dir(tmp_path / "f")


def test_an_existing_data_directory_open_to_others_is_made_private(tmp_path):
    (tmp_path / "eva").mkdir(mode=0o755)
    (tmp_path / "eva").chmod(0o755)  # as an older Eva (or the umask) left it
    assert stat.S_IMODE(data_dir(tmp_path / "eva").stat().st_mode) == 0o700
