"""`eva demo`: a scripted session in the simulated world, the same for the same seed.

The person stands, walks, leaves the head's reach and comes back (hardware/sim
scenarios); Eva is greeted, follows, is stopped, looks left, learns the person,
names them, looks at the table, says what is on it and says goodbye. Where espeak-ng and
a recogniser are installed the script is said into the recogniser (a line not understood
is said again, more slowly), so the demo runs the real speech path; otherwise, or with
--typed, it is handed over as text.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

from app.config import Config, set_value
from app.devices import session_language
from app.listening import SpokenScript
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


def spoken_schedule(config: Config) -> SpokenScript | None:
    """The script said by espeak-ng into the configured recogniser; None (and why) if either
    is missing here."""
    from speech.engines import EngineError, make_recognizer

    if shutil.which("espeak-ng") is None:
        print("demo: espeak-ng is not installed; the script goes in as text", file=sys.stderr)
        return None
    s = config.speech
    language = session_language(config)
    try:
        # The script is said by espeak-ng: pocketsphinx, where it is the engine, listens with
        # its espeak adaptation; Whisper (the default) hears it as it hears people.
        recognizer = make_recognizer(
            s.engine, language, s.vosk_model or None, "espeak", s.whisper_model or None, s.language
        )
    except EngineError as err:
        print(f"demo: no recogniser ({err}); the script goes in as text", file=sys.stderr)
        return None
    voice = config.speaker.voice or s.language
    return SpokenScript(
        demo_schedule(), recognizer, language, s.confidence_threshold, voice, s.wake_word
    )


def spoken_summary(heard: list[dict]) -> str:
    """How many script lines the recogniser took as said, first time or when said again."""
    lines = [h for h in heard if h["attempt"] == 1]
    right = [h for h in heard if h["heard"].lower() == h["said"].lower()]
    again = sum(h["attempt"] > 1 for h in right)
    text = f"demo: spoken by espeak-ng, {len(right)} of {len(lines)} lines heard as said"
    text += f" ({again} when said again)" if again else ""
    wrong = [h for h in heard if h["heard"].lower() != h["said"].lower()]
    return text + "".join(f"\ndemo:   said {h['said']!r}, heard {h['heard']!r}" for h in wrong)


def people_summary(people: dict) -> str:
    """Whether the head followed the poster, and how long it kept each turned person."""
    frames = people.get("poster_frames", 0)
    text = (
        "the head never followed the poster"
        if not frames
        else (f"the head followed the poster on {frames} frames")
    )
    for turn in people.get("turns", []):
        text += (
            f"; {turn['person']} turned away for {turn['turned_s']} s at {turn['at_s']} s and "
            f"was kept {turn['kept_s']} s"
            + (", followed again after" if turn["same_person_after"] else ", then lost")
        )
    return text


def run_demo(config: Config, options: RunOptions, spoken: bool = True) -> int:
    # The demo's world: the head starts facing a poster, the person turns round once; the
    # depth camera's people keep the head off the poster and on the turned person.
    set_value(config, "sim.scenario", "demo")
    set_value(config, "follow.depth", True)
    if config.speaker.kind == "auto":
        set_value(config, "speaker.kind", "transcript")
    options.simulated = True
    # The simulated person is learnt into a database of its own, every run anew: the
    # demo never touches the people you enrolled (nor meets its "Anna" there). The
    # recogniser loads in a thread while the world is built.
    with (
        tempfile.TemporaryDirectory(prefix="eva-demo-faces-") as faces,
        ThreadPoolExecutor(1, thread_name_prefix="demo-voice") as pool,
    ):
        options.faces_dir = faces
        schedule = pool.submit(
            lambda: (spoken_schedule(config) if spoken else None) or demo_schedule()
        )
        code, report = run_session(config, options, schedule=schedule)
        schedule = schedule.result()
    if report["exit"] == "start_failed":  # nothing to sum up; the messages above say why
        return code
    follow = report.get("follow", {})
    centred = follow.get("centred_fraction")  # None: no following frame had the face in reach
    centred = "-" if centred is None else f"{centred:.1%}"
    print(
        f"demo: {' -> '.join(report['states'])}\n"
        f"demo: face centred in {centred} of the following frames "
        f"in reach, reacquired: {follow.get('reacquired')}, stop took {report['preempt_ms']} ms, "
        f"{report.get('sim_s')} s simulated in {report['wall_s']} s\n"
        f"demo: {people_summary(report.get('people', {}))}",
        file=sys.stderr,
    )
    if isinstance(schedule, SpokenScript):
        print(spoken_summary(schedule.heard), file=sys.stderr)
    return code
