"""The `eva` command. Each module of app/commands/ adds its own subcommands.

A module there defines `register(cli: Commands)` and gives every parser it adds a
`handler(args) -> int`; `eva eval X` and `eva bench X` collect evaluations and
benchmarks from all of them. Building the parser imports every command module, so their
top levels import only the standard library and light modules: OpenCV, SciPy, numpy,
the state chart and the speech engines are imported by the handlers that use them, and
`eva --help` or `eva people list` do not wait for them.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import signal
import sys
import threading
from dataclasses import dataclass

import app.commands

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


def tell_left_out(skipped: list[str], source: str | os.PathLike[str]) -> None:
    """Name on stderr each file a command left out of `source` and why, then how many: a
    figure measured on fewer files than given must say so."""
    for message in skipped:
        print(f"left out {message}", file=sys.stderr)
    if skipped:
        print(f"{len(skipped)} left out of {source}", file=sys.stderr)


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


class Terminated(KeyboardInterrupt):
    """SIGTERM, taken as Ctrl-C is: a session ends as goodbye would (its report, video
    and recording written), any other command stops where it is."""


def _terminate(signum, frame) -> None:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    on_main = threading.current_thread() is threading.main_thread()  # signals need it
    previous = signal.signal(signal.SIGTERM, _terminate) if on_main else None
    try:
        return _run(args)
    finally:
        if previous is not None:  # main() called in-process (tests) leaves the caller's as it was
            signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    logging.basicConfig(
        level=logging.DEBUG if getattr(args, "verbose", False) else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    one_blas_thread()
    try:
        return args.handler(args)
    except KeyboardInterrupt as stop:
        print("eva: interrupted", file=sys.stderr)
        return 143 if isinstance(stop, Terminated) else 130
    except Exception as err:
        if not isinstance(err, _answered_errors()):
            raise
        print(f"eva: {err}", file=sys.stderr)
        return EXIT_FAILED


def one_blas_thread() -> None:
    """One BLAS thread: Eva's own threads (capture, activity, listening) already fill a
    small CPU, and idle BLAS threads spinning beside them made segmentation 2x slower.

    The variables reach the BLAS libraries numpy and SciPy load later (the handlers import
    them); threadpoolctl limits those already loaded (main called in a process that has).
    """
    for variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
        os.environ[variable] = "1"
    if "numpy" in sys.modules:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1, user_api="blas")


def _answered_errors() -> tuple[type[Exception], ...]:
    """The errors `eva` answers with one line instead of a traceback: bad input, files,
    devices, engines. Imported once one is raised, as their modules load numpy."""
    from app.config import ConfigError
    from hardware.protocols import DeviceError
    from speech.engines.base import EngineError

    return (ConfigError, OSError, ValueError, DeviceError, EngineError)


if __name__ == "__main__":
    sys.exit(main())
