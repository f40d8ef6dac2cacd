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
