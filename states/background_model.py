"""A model that may take a minute to make (the built-in object model trains on first use),
loaded in a thread of its own so the head sees, follows and answers meanwhile.

`model()` gives the model once it is there; until then it raises `ModelNotReady`, which
says how far the loading is, and the activity answers "I am still learning the objects".
Unless told `background = True` (app/runner.py does for a session someone watches) the
model is waited for at start: a session nobody watches (the simulated world run as fast
as it goes, a replay, a test) is the same whether the model was cached or trained.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

# A foreground wait looks this often whether it was given up (Ctrl-C at start).
GIVE_UP_POLL_S = 0.1
# progress(done, total, what): `what` names the step just begun ("mug_1", "loading ...")
Progress = Callable[[int, int, str], None]


class ModelNotReady(RuntimeError):
    """Asked for the model while it is still being made; `done` of `total` steps so far."""

    def __init__(self, done: int, total: int):
        self.done, self.total = done, total
        share = f" ({done} of {total})" if total else ""
        super().__init__(f"the object model is still being prepared{share}")


class WaitGivenUp(RuntimeError):
    """Ctrl-C while the session's start waited for the model: the start fails at once
    (the loading goes on in its daemon thread, and ends with the process)."""

    def __init__(self, done: int, total: int):
        share = f" ({done} of {total} steps done)" if total else ""
        super().__init__(f"stopped before it was ready{share}")


class BackgroundModel:
    """`load(progress)` run once, in a daemon thread; watchers hear its progress and end."""

    def __init__(self, load: Callable[[Progress], object], background: bool = False):
        self._load = load
        self.background = background
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._given_up = threading.Event()
        self._thread: threading.Thread | None = None
        self._model: object | None = None
        self._error: Exception | None = None
        self._progress = (0, 0, "")
        self._watchers: list[Callable[[int, int, str, bool], None]] = []

    def watch(self, watcher: Callable[[int, int, str, bool], None]) -> None:
        """`watcher(done, total, what, finished)` on every step, from the loading thread;
        once more with finished=True when the model is there or failed."""
        with self._lock:
            self._watchers.append(watcher)

    def start(self) -> None:
        """Begin loading (once); in the foreground when `background` is False."""
        with self._lock:
            if self._thread is not None:
                return
            self._thread = threading.Thread(target=self._run, name="object-model", daemon=True)
            self._thread.start()
        if not self.background:
            while not self._done.wait(GIVE_UP_POLL_S):
                if self._given_up.is_set():
                    self._tell(True, last=True)  # the bar ends here, not after the exit
                    raise WaitGivenUp(*self._progress[:2])

    def give_up(self) -> None:
        """End a foreground wait in `start` (from a signal handler: only sets an event)."""
        self._given_up.set()

    @property
    def given_up(self) -> bool:
        return self._given_up.is_set()

    def model(self) -> object:
        """The model; ModelNotReady while it is made; the loading's own error if it failed."""
        self.start()
        if not self._done.is_set():
            done, total, _ = self._progress
            raise ModelNotReady(done, total)
        if self._error is not None:
            raise self._error
        return self._model

    def wait(self, timeout: float | None = None) -> bool:
        """Start loading and wait for it to end (True) or for `timeout` seconds (False)."""
        self.start()
        return self._done.wait(timeout)

    def loaded(self) -> object | None:
        """The model if it is there, else None (without starting or waiting)."""
        return self._model if self._done.is_set() else None

    @property
    def progress(self) -> tuple[int, int, str]:
        return self._progress

    @property
    def error(self) -> Exception | None:
        """Why the loading failed, once it has; else None."""
        return self._error

    def _report(self, done: int, total: int, what: str) -> None:
        self._progress = (done, total, what)
        self._tell(False)

    def _tell(self, finished: bool, last: bool = False) -> None:
        """Every watcher hears the progress; `last`: for the last time (they are dropped)."""
        with self._lock:
            watchers = list(self._watchers)
            if last:
                self._watchers.clear()
        done, total, what = self._progress
        for watcher in watchers:
            watcher(done, total, what, finished)

    def _run(self) -> None:
        try:
            self._model = self._load(self._report)
        except Exception as err:  # noqa: BLE001 - kept and raised again by model()
            self._error = err
        try:
            self._tell(True)
        finally:
            self._done.set()
