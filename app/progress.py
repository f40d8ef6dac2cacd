"""Progress of the jobs that take more than a few seconds, as a bar in the terminal.

One `TerminalBar` per job: call it with (done, total, what) as the job goes; the bar is
drawn on stderr (tqdm), appears at the first call, and `finish()` fills and closes it. A
job that never calls it (a model loaded from its cache) draws no bar.
"""

from __future__ import annotations

import sys
from typing import TextIO

from tqdm import tqdm


class TerminalBar:
    """A tqdm bar for one job; callable as a progress callback."""

    def __init__(self, job: str, unit: str = "step", stream: TextIO | None = None):
        self.job = job
        self.unit = unit
        self.stream = stream
        self._bar: tqdm | None = None

    def __call__(self, done: int, total: int, what: str = "") -> None:
        if self._bar is None:
            self._bar = tqdm(
                total=total or None,
                desc=self.job,
                unit=self.unit,
                file=self.stream or sys.stderr,
                mininterval=0.5,
                dynamic_ncols=True,
            )
        bar = self._bar
        if total and bar.total != total:
            bar.total = total
        bar.n = done
        if what:
            bar.set_postfix_str(what, refresh=False)
        bar.refresh()

    def finish(self, done: bool = True) -> None:
        """The job ended: a bar that was drawn is filled (or, not `done`, left) and closed."""
        if self._bar is not None:
            if done and self._bar.total:
                self._bar.n = self._bar.total
                self._bar.set_postfix_str("done", refresh=False)
            self._bar.close()
            self._bar = None
