"""Test-wide set-up: Eva's data directory is a temporary one, never the user's."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_data_dir(tmp_path_factory):
    """One data directory for the whole run (child processes inherit it), so the built-in
    object model is trained at most once per test run and nothing touches ~/.local."""
    path = tmp_path_factory.mktemp("eva-data")
    patch = pytest.MonkeyPatch()
    patch.setenv("EVA_DATA_DIR", str(path))
    yield path
    patch.undo()


@pytest.fixture
def data_dir_with_models(tmp_path, _private_data_dir):
    """A fresh data directory (no people) holding the object models trained so far in this
    run, so a test that enrolls people need not train the built-in objects again."""
    import shutil

    data = tmp_path / "data"
    data.mkdir()
    if (_private_data_dir / "objects").is_dir():
        shutil.copytree(_private_data_dir / "objects", data / "objects")
    return data
