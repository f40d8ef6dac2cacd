"""The `eva` command: demo, run, diagram, config."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from app.config import ConfigError, dump_toml, load_config, set_value
from app.demo import run_demo
from app.runner import RunOptions, run_session

log = logging.getLogger("eva")


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="TOML configuration file")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")


def _session_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, help="seed of the simulated world (sim.seed)")
    parser.add_argument("--video", metavar="OUT.mp4", help="write the annotated view")
    parser.add_argument("--report", metavar="OUT.json", help="write the session report")


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="eva", description="Eva, a conversational pan/tilt robot head."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = sub.add_parser("demo", help="a scripted session in the simulated world")
    _common(demo)
    _session_flags(demo)

    run = sub.add_parser("run", help="run Eva on the configured devices")
    _common(run)
    _session_flags(run)
    run.add_argument("--sim", action="store_true", help="use the simulated world")
    run.add_argument(
        "--commands",
        metavar="FILE|-",
        default="-",
        help="commands, one per line, optionally time-stamped ('12.5 follow me'); - = stdin",
    )

    diagram = sub.add_parser("diagram", help="write the state chart")
    diagram.add_argument("--format", choices=("mermaid", "svg", "dot"), default="mermaid")
    diagram.add_argument("--output", "-o", metavar="FILE", help="file to write (default stdout)")

    config = sub.add_parser("config", help="configuration")
    config_sub = config.add_subparsers(dest="config_command", required=True, metavar="ACTION")
    show = config_sub.add_parser("show", help="print the effective configuration")
    _common(show)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if getattr(args, "verbose", False) else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        if args.command == "diagram":
            return _diagram(args)
        config = load_config(args.config)
        if getattr(args, "seed", None) is not None:
            set_value(config, "sim.seed", args.seed)
        if args.command == "config":
            sys.stdout.write(dump_toml(config))
            return 0
        options = RunOptions(video=args.video, report=args.report)
        if args.command == "demo":
            return run_demo(config, options)
        options.simulated = args.sim
        options.commands = args.commands
        return run_session(config, options)[0]
    except (ConfigError, OSError, ValueError) as err:
        print(f"eva: {err}", file=sys.stderr)
        return 2


def _diagram(args: argparse.Namespace) -> int:
    from statemachine.contrib.diagram import formatter

    from states.chart import EvaChart

    try:
        text = formatter.render(EvaChart, args.format)
    except Exception as err:  # Graphviz missing or failing: say what to install
        if args.format == "svg":
            raise OSError(
                f"svg needs Graphviz's dot ({err}); install it: apt-get install graphviz"
            ) from err
        raise
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
