"""`eva demo`, `eva run`, `eva config show`, `eva diagram`: sessions and their set-up."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import Commands, add_common
from app.cli_args import decimal
from app.json_out import strict_json

if TYPE_CHECKING:
    from app.config import Config
    from app.runner import RunOptions

# speech.command_file's MAX_SESSION_S, written out so that building the parser imports no
# speech package; tests/bad_input/test_command_input.py checks they agree.
LONGEST_SESSION_S = 24 * 3600.0


def register(cli: Commands) -> None:
    demo = cli.top.add_parser("demo", help="a scripted session in the simulated world")
    add_common(demo)
    _session_flags(demo)
    demo.add_argument(
        "--typed",
        action="store_true",
        help="hand the script over as text (default: said by espeak-ng into the recogniser)",
    )
    demo.set_defaults(handler=_demo)

    run = cli.top.add_parser("run", help="run Eva on the configured devices")
    add_common(run)
    _session_flags(run)
    run.add_argument("--sim", action="store_true", help="use the simulated world")
    run.add_argument(
        "--commands",
        metavar="FILE|-",
        default="-",
        help="commands, one per line, optionally time-stamped ('12.5 follow me'); - = stdin",
    )
    run.add_argument("--listen", action="store_true", help="commands from the microphone")
    run.add_argument(
        "--wav", action="append", default=[], metavar="FILE", help="commands spoken in a WAV"
    )
    run.add_argument("--record", metavar="DIR", help="record frames, poses and commands")
    run.add_argument(
        "--max-s",
        type=decimal(0.1, LONGEST_SESSION_S),
        metavar="S",
        help="say goodbye after S seconds of session time at the latest",
    )
    run.set_defaults(handler=_run)

    replay = cli.top.add_parser("replay", help="re-run perception and the chart on a recording")
    replay.add_argument("folder", metavar="DIR", help="a folder written by eva run --record")
    replay.add_argument("--report", metavar="OUT.json", help="write the replay's report")
    add_common(replay)
    replay.set_defaults(handler=_replay)

    diagram = cli.top.add_parser("diagram", help="write the state chart")
    diagram.add_argument("--format", choices=("mermaid", "svg", "dot"), default="mermaid")
    diagram.add_argument("--output", "-o", metavar="FILE", help="file to write (default stdout)")
    diagram.set_defaults(handler=_diagram)

    soak = cli.bench.add_parser("soak", help="the simulated world under commands for M minutes")
    soak.add_argument("--minutes", type=float, default=5.0, help="wall-clock minutes (default 5)")
    soak.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    add_common(soak)
    soak.set_defaults(handler=_soak)

    config = cli.top.add_parser("config", help="configuration")
    config_sub = config.add_subparsers(dest="config_command", required=True, metavar="ACTION")
    show = config_sub.add_parser("show", help="print the effective configuration")
    add_common(show)
    show.set_defaults(handler=_config_show)


def _session_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, help="seed of the simulated world (sim.seed)")
    parser.add_argument("--video", metavar="OUT.mp4", help="write the annotated view")
    parser.add_argument("--report", metavar="OUT.json", help="write the session report")
    parser.add_argument("--dashboard", action="store_true", help="serve the live dashboard")
    parser.add_argument("--host", help="dashboard address (dashboard.host, default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="dashboard port (dashboard.port, default 8080)")
    parser.add_argument(
        "--ros", action="store_true", help="be a ROS 2 peer: topics under ros.namespace (/eva)"
    )


def config_of(args: argparse.Namespace) -> Config:
    """The configuration file of --config with the command line's overrides applied."""
    from app.config import load_config, set_value

    config = load_config(args.config)
    if getattr(args, "seed", None) is not None:
        set_value(config, "sim.seed", args.seed)
    return config


def _demo(args: argparse.Namespace) -> int:
    from app.demo import run_demo
    from app.runner import RunOptions

    options = RunOptions(video=args.video, report=args.report)
    _dashboard_options(options, args)
    return run_demo(config_of(args), options, spoken=not args.typed)


def _dashboard_options(options: RunOptions, args: argparse.Namespace) -> None:
    options.dashboard, options.host, options.port = args.dashboard, args.host, args.port
    options.data_dir = args.data_dir
    options.ros = args.ros


def _run(args: argparse.Namespace) -> int:
    from app.runner import RunOptions, run_session

    options = RunOptions(
        video=args.video,
        report=args.report,
        simulated=args.sim,
        commands=args.commands,
        max_s=args.max_s,
        record=args.record,
        listen=args.listen,
        wavs=tuple(args.wav),
    )
    _dashboard_options(options, args)
    return run_session(config_of(args), options)[0]


def _replay(args: argparse.Namespace) -> int:
    from app.replay import replay
    from app.runner import EXIT_SAYS, make_report

    started = time.perf_counter()
    session = replay(args.folder, args.data_dir)
    report = make_report(session, session.chart, time.perf_counter() - started)
    text = strict_json(report, indent=2)
    if args.report:
        Path(args.report).write_text(text + "\n", encoding="utf-8")
    else:
        print(text)
    for problem in session.chart.problems:
        print(f"eva: {problem}", file=sys.stderr)
    if report["exit"] != "end":  # as `eva run`: a session that did not end well is a failure
        print(
            f"eva: the replay {EXIT_SAYS[report['exit']]}; see the messages above", file=sys.stderr
        )
        return 2
    return 0


def _soak(args: argparse.Namespace) -> int:
    from app.progress import TerminalBar
    from app.soak import soak

    bar = TerminalBar("soak", unit="s")
    try:
        figures = soak(config_of(args), args.minutes, progress=bar)
    finally:
        bar.finish()
    text = strict_json(figures, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    print(text)
    growth = figures["rss_mb_end"] / figures["rss_mb_start"] - 1.0
    print(
        f"rss growth {growth:+.1%} (target < 10 %); threads {figures['threads_start']} -> "
        f"{figures['threads_end']}; errors {figures['errors']}",
        file=sys.stderr,
    )
    return 0


def _config_show(args: argparse.Namespace) -> int:
    from app.config import dump_toml

    sys.stdout.write(dump_toml(config_of(args)))
    return 0


def _diagram(args: argparse.Namespace) -> int:
    from states.chart import EvaChart

    if args.format == "svg":  # Graphviz's drawing where dot is installed, else Eva's own
        from app.chart_svg import render_chart

        text = render_chart(EvaChart)
    else:
        from statemachine.contrib.diagram import formatter

        text = formatter.render(EvaChart, args.format)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return 0
