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


@pytest.fixture(scope="session")
def mesh_dir(tmp_path_factory):
    """Meshes of two classes, two instances each, one folder per class (as `objects train`
    reads them): small enough that a model trains in seconds."""
    from perception.procedural_objects import make_object
    from tests.test_pointcloud import write_obj

    root = tmp_path_factory.mktemp("meshes")
    for kind in ("ball", "box"):
        (root / kind).mkdir()
        for instance in (0, 1):
            write_obj(make_object(kind, instance), root / kind / f"{kind}{instance}.obj")
    return root
