"""`eva demo`: a scripted session in the simulated world, the same for the same seed.

The person stands, walks, leaves the head's reach and comes back (hardware/sim
scenarios); Eva is greeted, follows, is stopped, looks left and says goodbye.
"""

from __future__ import annotations

import sys

from app.config import Config, set_value
from app.runner import RunOptions, run_session
from app.schedule import CommandSchedule
from speech.command_file import read_commands

# Session seconds; the person starts walking at 4 s, is back in reach by about 25 s and
# then stands at azimuth 50, in view when the head looks left. The table is below ahead.
DEMO_SCRIPT = """\
1.0 hello
3.0 follow me
32.0 stop
34.0 look left
35.0 learn person Anna
42.0 who am i
44.0 look down
46.0 what is this
50.0 goodbye
"""


def demo_schedule() -> CommandSchedule:
    return CommandSchedule(read_commands(DEMO_SCRIPT.splitlines(), "demo script").commands)


def run_demo(config: Config, options: RunOptions) -> int:
    set_value(config, "sim.scenario", "walk")
    if config.speaker.kind == "auto":
        set_value(config, "speaker.kind", "transcript")
    options.simulated = True
    code, report = run_session(config, options, schedule=demo_schedule())
    follow = report.get("follow", {})
    print(
        f"demo: {' -> '.join(report['states'])}\n"
        f"demo: face centred in {follow.get('centred_fraction', 0):.1%} of the following frames "
        f"in reach, reacquired: {follow.get('reacquired')}, stop took {report['preempt_ms']} ms, "
        f"{report.get('sim_s')} s simulated in {report['wall_s']} s",
        file=sys.stderr,
    )
    return code
