"""Runs a session from the command line's options and writes its report and video."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path

from app.config import Config
from app.devices import build, session_language
from app.json_out import strict_json
from app.listening import HeardCommands, wav_stream
from app.overlay import VideoSink
from app.paths import data_dir
from app.progress import TerminalBar
from app.recording import Recorder, RecordingDepthCamera
from app.schedule import CommandSchedule, TypedCommands
from app.session import LiveSession, LockstepSession, Session, SimulatedSession
from speech.command_file import MAX_SESSION_S, iter_commands, open_commands, stdin_lines
from speech.commands import CommandLanguage

# Exit codes: 0 the session ended normally, 2 bad input or a device failed at start.
EXIT_OK, EXIT_FAILED = 0, 2


@dataclass
class RunOptions:
    video: str | None = None
    report: str | None = None
    simulated: bool = False
    commands: str = "-"
    max_s: float | None = None
    record: str | None = None
    listen: bool = False  # commands from the microphone
    wavs: tuple[str, ...] = ()  # ... or spoken in these WAV files
    dashboard: bool = False
    host: str | None = None
    port: int | None = None
    data_dir: str | None = None
    faces_dir: str | None = None  # the face database, if not in the data directory
    ros: bool = False  # a ROS 2 peer (also when ros.enabled)


def schedule_for(commands: str, max_s: float | None = None):
    """Commands from a file, or from stdin (a pipe or typed live on a terminal) as they
    are read. A time stamp beyond the session's end (`max_s`, at most MAX_SESSION_S) is
    skipped: nothing would ever run it."""
    longest = min(max_s, MAX_SESSION_S) if max_s is not None else MAX_SESSION_S
    if commands == "-":
        if sys.stdin.isatty():
            print(
                "Type commands (e.g. 'follow me', 'stop', 'goodbye'); Ctrl-D ends.",
                file=sys.stderr,
            )
        return TypedCommands(iter_commands(stdin_lines(), "<stdin>", longest), _tell)
    read = open_commands(commands, longest)
    for problem in read.problems:
        _tell(f"skipped {problem}")
    return CommandSchedule(read.commands, tell=_tell)


def _tell(message: str) -> None:
    print(f"eva: {message}", file=sys.stderr, flush=True)


def run_session(config: Config, options: RunOptions, schedule=None) -> tuple[int, dict]:
    """Build the devices, run until the chart ends, write the report; (exit code, report).

    `schedule` may be a Future of one: it is waited for once the devices are built, so a
    schedule that takes a moment to make (a recogniser to load) is made meanwhile."""
    if options.report:
        _check_writable(Path(options.report))
    faces = Path(options.faces_dir) if options.faces_dir else None
    built = build(config, options.simulated, data_dir(options.data_dir), faces)
    if isinstance(schedule, Future):
        schedule = schedule.result()
    robot = built.robot
    ros = _start_ros(config, options, robot)
    language = session_language(config)
    microphone = None
    if schedule is None and (options.listen or options.wavs):
        schedule, microphone = _spoken(config, options, robot, language)
    elif schedule is None:
        schedule = schedule_for(options.commands, options.max_s)
    video = None
    if options.video:
        video = VideoSink(options.video, config.sim.fps, (robot.camera.width, robot.camera.height))
    recorder = None
    if options.record:
        geometry = {"width": robot.camera.width, "height": robot.camera.height}
        geometry["fov_deg"] = list(robot.camera.fov_deg)
        recorder = Recorder(options.record, dataclasses.asdict(config), geometry, config.sim.fps)
        if robot.depth is not None:
            robot.depth = RecordingDepthCamera(robot.depth, recorder)
    board, dashboard = _start_dashboard(config, options, ros.board if ros else None)
    common = {"video": video, "max_s": options.max_s, "recorder": recorder, "status": board}
    session: Session
    if built.world is not None:
        paced = isinstance(schedule, TypedCommands | HeardCommands) or board is not None
        session = SimulatedSession(
            robot, built.world, language, schedule, fps=config.sim.fps, paced=paced, **common
        )
    else:
        # A video file or image folder is read as fast as asked: play it at its frame rate.
        recorded = not config.camera.source.isdigit()
        period = 1.0 / config.sim.fps if recorded else 0.0
        session = LiveSession(robot, language, schedule, period_s=period, **common)
    watched = built.world is None or session.paced
    _prepare_objects(robot, board, background=watched)
    started = time.perf_counter()
    try:
        chart = session.run()
    finally:
        if video is not None:
            video.close()
        if dashboard is not None:
            dashboard.stop()
        if ros is not None:
            ros.stop()
        if microphone is not None:
            microphone.close()
    report = make_report(session, chart, time.perf_counter() - started)
    if options.report:
        text = strict_json(report, indent=2)  # a NaN is null, not a crash that loses the report
        Path(options.report).write_text(text + "\n", encoding="utf-8")
    for problem in chart.problems:
        print(f"eva: {problem}", file=sys.stderr)
    if report["exit"] != "end":
        print(f"eva: {EXIT_SAYS[report['exit']]}; see the messages above", file=sys.stderr)
        return EXIT_FAILED, report
    return EXIT_OK, report


def _prepare_objects(robot, board, background: bool) -> None:
    """How the object model gets ready: in the background when someone watches (the head is
    live meanwhile; "what is this" answers that Eva is still learning), else at start, so
    a simulated session is the same whether the model was cached or trained. Either way its
    training shows a bar in the terminal and a progress line on the dashboard."""
    objects = robot.objects
    if objects is None:
        return
    objects.background = background
    job = "preparing the object model"
    bar = TerminalBar(job)

    def show(done: int, total: int, what: str, finished: bool) -> None:
        if not finished:
            bar(done, total, what)
            if board is not None:
                board.job(job, done, total, what)
            return
        bar.finish(done=not objects.given_up)
        if board is not None:
            board.job_done(job)
        if objects.error is not None and background:
            print(
                f"eva: object model: {objects.error}; 'what is this' cannot be answered",
                file=sys.stderr,
            )

    objects.watch(show)


def _spoken(config: Config, options: RunOptions, robot, language: CommandLanguage):
    """(schedule, microphone or None) for spoken commands; EngineError says what is missing."""
    from hardware.microphone import Microphone
    from speech.engines import make_recognizer

    s = config.speech
    recognizer = make_recognizer(
        s.engine, language, s.vosk_model or None, s.adaptation, s.whisper_model or None, s.language
    )
    microphone = None
    if options.wavs:
        stream = wav_stream(options.wavs)
    else:
        microphone = Microphone(s.device or None)
        microphone.open()
        stream = microphone.chunks()
    muted = lambda: bool(getattr(robot.speaker, "speaking", False))  # noqa: E731
    heard = HeardCommands(
        recognizer, stream, language, s.confidence_threshold, muted, wake_word=s.wake_word
    )
    return heard, microphone


def _start_ros(config: Config, options: RunOptions, robot):
    """The ROS 2 interface for --ros or ros.enabled, else None. One that cannot start is an
    error naming why (RosError: exit 2): asked to be a ROS 2 peer, Eva does not run alone."""
    if not (options.ros or config.ros.enabled):
        return None
    from app.ros.node import RosBoard, RosInterface

    ros = RosInterface(config.ros, RosBoard(), robot).start()
    print(f"eva: ROS 2 on {ros.where}", file=sys.stderr)
    return ros


def _check_writable(path: Path) -> None:
    """Refuse a report path now that would fail only after the whole session."""
    folder = path.parent  # "." for a bare file name
    if path.is_dir():
        raise ValueError(f"--report {path}: is a folder; name the file to write")
    if not folder.is_dir():
        raise ValueError(f"--report {path}: there is no folder {folder}")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"--report {path}: the folder {folder} is not writable")


def _start_dashboard(config: Config, options: RunOptions, board=None):
    """(board, server) for --dashboard, or (board, None); a busy port is said, not fatal.
    `board` is the ROS 2 interface's, which the dashboard then reads too."""
    if not options.dashboard:
        return board, None
    from app.dashboard import Dashboard, DashboardError
    from app.status import StatusBoard

    shared, board = board, board or StatusBoard()
    host = options.host or config.dashboard.host
    port = options.port if options.port is not None else config.dashboard.port
    try:
        dashboard = Dashboard(board, host, port, token=config.dashboard.token or None).start()
    except DashboardError as err:
        print(f"eva: no dashboard: {err}; Eva runs on without it", file=sys.stderr)
        return shared, None
    print(f"eva: dashboard at {dashboard.url}", file=sys.stderr)
    return board, dashboard


# A session's report says how it ended: "end" (goodbye), or why not.
EXIT_SAYS = {"start_failed": "could not start", "stopped": "stopped before the session ended"}


def _exit_of(started: bool, ended: bool) -> str:
    if not started:
        return "start_failed"
    return "end" if ended else "stopped"


def make_report(session: Session, chart, wall_s: float) -> dict:
    started = "main" in chart.visited
    report = {
        "states": chart.visited,
        "commands": session.log.commands,
        "preempt_ms": round(max(session.log.preempt_ms), 2) if session.log.preempt_ms else None,
        "exit": _exit_of(started, chart.is_terminated),
        "problems": chart.problems,
        "transcript": list(getattr(session.robot.speaker, "transcript", [])),
        "wall_s": round(wall_s, 2),
    }
    heard = getattr(session.schedule, "heard", None)
    if heard is not None:
        report["heard"] = list(heard)  # what a recogniser made of each utterance
    if isinstance(session, LockstepSession):
        report["follow"] = session.meter.summary()
        report["people"] = session.people.summary()
        report["sim_s"] = round(session.now(), 3)
    return report
