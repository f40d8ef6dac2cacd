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


@pytest.fixture
def sigint_as_at_a_terminal():
    """SIGINT raises KeyboardInterrupt during the test, as in a process started at a
    terminal, even where the test run was started with SIGINT ignored (a script's
    background job), which Eva, as Python does, leaves ignored."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


_exit_status = 0


def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


def pytest_unconfigure(config):
    """A thread a test left running (a server a failed test never stopped) would keep the
    interpreter from exiting after the summary, and CI would wait for it until its limit.
    Name such threads and exit failed instead."""
    import os
    import sys
    import threading
    import time

    deadline = time.monotonic() + 10  # request threads end at their own deadlines
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join(max(0.0, deadline - time.monotonic()))
    left = [t.name for t in threading.enumerate() if t.is_alive() and not t.daemon]
    left = [name for name in left if name != threading.main_thread().name]
    if left:
        print(
            f"\ntests left threads running: {', '.join(left)}; exiting without them",
            file=sys.stderr,
            flush=True,
        )
        sys.stdout.flush()
        os._exit(_exit_status or 1)
