"""Progress of the slow jobs: the terminal bar, and the dashboard's line while a person is
learnt."""

from __future__ import annotations

import io

from app.config import Config, set_value
from app.devices import build, session_language
from app.progress import TerminalBar
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from app.status import StatusBoard
from speech.command_file import TimedCommand


def test_the_bar_counts_the_steps_names_the_last_and_fills_at_the_end():
    out = io.StringIO()
    bar = TerminalBar("training", unit="mesh", stream=out)
    bar(0, 4, "mug-0")
    bar(2, 4, "bowl-1")
    assert "2/4" in out.getvalue() and "bowl-1" in out.getvalue()
    bar.finish()
    assert out.getvalue().rstrip().endswith("done]") and "4/4" in out.getvalue()


def test_a_job_given_up_leaves_its_bar_where_it_was_and_ends_the_line():
    out = io.StringIO()
    bar = TerminalBar("training", unit="mesh", stream=out)
    bar(2, 4, "bowl-1")
    bar.finish(done=False)
    assert "4/4" not in out.getvalue() and "done]" not in out.getvalue()
    assert out.getvalue().endswith("\n") and "2/4" in out.getvalue().splitlines()[-1]


def test_a_job_that_never_reports_draws_no_bar():
    out = io.StringIO()
    TerminalBar("loading", stream=out).finish()
    assert out.getvalue() == ""


class JobBoard(StatusBoard):
    """A status board that keeps every job line it was given."""

    def __init__(self):
        super().__init__()
        self.lines = []

    def job(self, name, done, total, what=""):
        super().job(name, done, total, what)
        self.lines.append((name, done, total))


def test_learning_a_person_shows_a_progress_line_that_ends_with_the_enrollment(tmp_path):
    config = Config()
    set_value(config, "speaker.kind", "transcript")
    set_value(config, "objects.depth", "none")
    set_value(config, "faces.images_per_person", 10)
    built = build(config, simulated=True, data=tmp_path / "data")
    board = JobBoard()
    schedule = CommandSchedule(
        [TimedCommand(0.5, "learn person Anna", 1), TimedCommand(8.0, "goodbye", 2)]
    )
    SimulatedSession(
        built.robot, built.world, session_language(config), schedule, status=board
    ).run()
    assert "Nice to meet you, Anna." in built.robot.speaker.transcript
    done = [d for name, d, total in board.lines if name == "learning Anna's face"]
    assert done == sorted(done) and done[-1] == 9 and len(done) >= 5
    assert all(total == 10 for _, _, total in board.lines)
    assert board.snapshot().jobs == ()  # the line went when the enrollment ended


def test_scipy_is_left_out_of_the_start_and_preloaded_beside_it():
    """Importing a session's code loads no SciPy; the preload thread loads what the first
    follow and "what is this" use, so neither imports it mid-stream."""
    import subprocess
    import sys

    code = (
        "import sys; import app.runner, app.demo\n"
        "assert not any(m.startswith('scipy') for m in sys.modules), 'scipy at start'\n"
        "from app.preload import MODULES, preload_in_background\n"
        "preload_in_background().join(60)\n"
        "assert all(m in sys.modules for m in MODULES), 'not preloaded'\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
