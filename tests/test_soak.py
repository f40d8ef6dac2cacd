"""The soak run: its schedule covers every command, and a short run ends cleanly."""

from app.config import load_config
from app.soak import FIRST, ROUND, SoakSchedule, soak


def test_schedule_cycles_commands_and_ends_with_goodbye():
    warmed = []
    schedule = SoakSchedule(minutes=0.0, on_warm=lambda: warmed.append(True))
    texts = [command.text for _, command in schedule.due(1000.0)]
    assert texts == ["goodbye"] and schedule.exhausted and warmed
    schedule = SoakSchedule(minutes=10.0, on_warm=lambda: None)
    texts = [command.text for _, command in schedule.due(2.5 * (len(FIRST) + len(ROUND)))]
    assert texts == list(FIRST) + list(ROUND)


def test_short_soak_ends_without_errors_or_leaked_threads(data_dir_with_models):
    seconds = []
    progress = lambda done, total, what: seconds.append((done, total, what))  # noqa: E731
    figures = soak(load_config(None), minutes=0.1, data=data_dir_with_models, progress=progress)
    assert {total for _, total, _ in seconds} == {6}  # 0.1 minutes
    done = [d for d, _, _ in seconds]
    assert done == sorted(done) and done[0] <= 1 and done[-1] == 6
    assert seconds[-1][2] == f"{figures['commands'] - 1} commands"  # before the goodbye
    assert figures["exit"] == "end"
    assert figures["errors"] == 0
    assert figures["threads_end"] == figures["threads_start"]
    assert figures["commands"] >= 3
