"""Ctrl-C and SIGTERM during a session: taken between frames, so the session ends as
goodbye would wherever the signal lands (app/stop_request.py)."""

import contextlib
import io
import os
import signal
import sys

import pytest

from app.config import load_config, set_value
from app.devices import build
from app.runner import make_report
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from app.stop_request import StopRequest
from speech.command_file import read_commands
from speech.commands import english


@pytest.mark.usefixtures("sigint_as_at_a_terminal")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["int", "term"])
def test_the_first_signal_asks_the_second_interrupts_and_the_handlers_come_back(signum):
    before = signal.getsignal(signum)
    with StopRequest() as stop:
        assert not stop.requested
        os.kill(os.getpid(), signum)
        assert stop.requested and stop.signum == signum
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
    assert signal.getsignal(signum) is before


def test_a_signal_ignored_by_whoever_started_eva_stays_ignored():
    """As Python leaves SIGINT alone when it starts with SIGINT ignored (a job put in the
    background by a script)."""
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with StopRequest() as stop:
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
            assert not stop.requested
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def interrupted_session(at: int) -> tuple[dict, list[str], int]:
    """A simulated session told "follow me" at 0.5 s and goodbye at 2 s, with SIGINT raised
    at the `at`-th Python line the main thread runs while "follow me" is delivered (0:
    none); (report, transcript, lines run during that delivery). The lines run vary a
    little from run to run (the activity's thread), so a late `at` may not be reached."""
    config = load_config(None)
    set_value(config, "speaker.kind", "transcript")
    set_value(config, "objects.depth", "none")
    built = build(config, simulated=True)
    schedule = CommandSchedule(read_commands(["0.5 follow me", "2 goodbye"]).commands)
    session = SimulatedSession(built.robot, built.world, english(), schedule)
    deliver, lines = session.deliver, [0]

    def count(frame, event, arg):
        lines[0] += 1
        if lines[0] == at:
            sys.settrace(None)
            signal.raise_signal(signal.SIGINT)
        return count

    def deliver_traced(t, command, source="script"):
        sys.settrace(count if command.text == "follow me" else None)
        try:
            deliver(t, command, source)
        finally:
            sys.settrace(None)

    session.deliver = deliver_traced
    with contextlib.redirect_stdout(io.StringIO()):
        chart = session.run()
    return make_report(session, chart, 0.0), built.robot.speaker.transcript, lines[0]


@pytest.mark.usefixtures("sigint_as_at_a_terminal")
def test_wherever_a_signal_lands_in_a_transition_the_session_ends_as_goodbye():
    """Raised as KeyboardInterrupt inside the chart's transition to "follow" (a state left,
    the next not entered, or the engine's lock held), the signal left the chart stuck: the
    goodbye after it went nowhere and the report said the session could not start. That
    failed CI once; the old code fails at several of these places."""
    report, _, lines = interrupted_session(0)
    assert report["exit"] == "end" and lines > 1000
    interrupted = 0
    for at in range(1, lines, lines // 40):
        report, transcript, ran = interrupted_session(at)
        if ran < at:
            continue  # this run ended its delivery before the `at`-th line
        interrupted += 1
        assert report["exit"] == "end", (at, report["states"])
        assert transcript[-1] == "Goodbye!"
        goodbye = report["commands"][-1]
        assert goodbye["text"] == "goodbye" and goodbye["t"] < 1.0, at  # the next frame
    assert interrupted >= 30
