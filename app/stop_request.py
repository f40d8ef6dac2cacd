"""Ctrl-C and SIGTERM while a session runs: a request to end as goodbye would, taken
between frames.

Raised as KeyboardInterrupt wherever the main thread happens to be, a signal could land
inside a chart transition (a state left, the next not yet entered) or a half-written
recording line; the goodbye sent after it then went nowhere, and the report said the
session could not start. So during a session the first signal only sets a flag that the
loop reads between frames. A second signal interrupts at once, for a session stuck
before its next frame.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """A context: while inside, SIGINT and SIGTERM ask the session to stop (`requested`).

    Only the main thread can take signals; a session run on another thread (a test, a
    script) keeps the handlers it found and is stopped as before."""

    def __init__(self, on_request: Callable[[], None] | None = None) -> None:
        """`on_request()` is called on the first signal, from the handler: it ends a wait
        the loop is stuck in (the object model at start), so it only sets an event."""
        self.signum: int | None = None
        self._on_request = on_request
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for signum in SIGNALS:
                if signal.getsignal(signum) == signal.SIG_IGN:
                    continue  # ignored by whoever started Eva (`eva run &` in a script)
                self._previous[signum] = signal.signal(signum, self._take)
        return self

    def __exit__(self, *exc) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()

    def _take(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
            if self._on_request is not None:
                self._on_request()
            return
        previous = self._previous.get(signum)
        if callable(previous):  # the second signal: what it did before the session (cli's)
            previous(signum, frame)
        raise KeyboardInterrupt
