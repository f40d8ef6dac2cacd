"""The `eva` command. Each module of app/commands/ adds its own subcommands.

A module there defines `register(cli: Commands)` and gives every parser it adds a
`handler(args) -> int`; `eva eval X` and `eva bench X` collect evaluations and
benchmarks from all of them.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from dataclasses import dataclass

from threadpoolctl import threadpool_limits

import app.commands
from app.config import ConfigError
from hardware.protocols import DeviceError
from speech.engines.base import EngineError

EXIT_FAILED = 2


@dataclass
class Commands:
    """The parsers a command module adds to: top level, `eva eval`, `eva bench`."""

    top: argparse._SubParsersAction
    eval: argparse._SubParsersAction
    bench: argparse._SubParsersAction


def add_common(parser: argparse.ArgumentParser) -> None:
    """Options every subcommand takes."""
    parser.add_argument("--config", metavar="FILE", help="TOML configuration file")
    parser.add_argument(
        "--data-dir",
        metavar="DIR",
        help="where Eva keeps its data (default: $EVA_DATA_DIR or ~/.local/share/eva)",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="eva", description="Eva, a conversational pan/tilt robot head."
    )
    top = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    evaluate = top.add_parser("eval", help="measure accuracy on a data set")
    evaluate_sub = evaluate.add_subparsers(dest="target", required=True, metavar="WHAT")
    bench = top.add_parser("bench", help="measure speed")
    bench_sub = bench.add_subparsers(dest="target", required=True, metavar="WHAT")
    commands = Commands(top, evaluate_sub, bench_sub)
    for module in sorted(pkgutil.iter_modules(app.commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"app.commands.{module.name}").register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if getattr(args, "verbose", False) else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    # One BLAS thread: Eva's own threads (capture, activity, listening) already fill a
    # small CPU, and idle BLAS threads spinning beside them made segmentation 2x slower.
    threadpool_limits(1, user_api="blas")
    try:
        return args.handler(args)
    except (ConfigError, OSError, ValueError, DeviceError, EngineError) as err:
        print(f"eva: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("eva: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
