"""`eva head check` and `eva head move PAN TILT`: bring-up of the Dynamixel head."""

from __future__ import annotations

import argparse
import time
from typing import TYPE_CHECKING

from app.cli import EXIT_FAILED, Commands, add_common
from app.cli_args import decimal

if TYPE_CHECKING:
    from hardware.dynamixel import DynamixelHead

# hardware.dynamixel's MODELS, written out so that building the parser imports no numpy;
# tests/test_cli.py checks they agree.
MODELS = ("AX-12A", "AX-18A", "XL430-W250", "XM430-W350")


def register(cli: Commands) -> None:
    head = cli.top.add_parser("head", help="check and move the Dynamixel head")
    sub = head.add_subparsers(dest="head_command", required=True, metavar="ACTION")
    check = sub.add_parser("check", help="ping both servos, report model, firmware, position")
    _bus_flags(check)
    check.set_defaults(handler=_check)
    move = sub.add_parser("move", help="move the head to PAN TILT degrees")
    move.add_argument("pan", type=decimal(-180, 180), help="degrees, positive to the left")
    move.add_argument("tilt", type=decimal(-180, 180), help="degrees, positive up")
    _bus_flags(move)
    move.set_defaults(handler=_move)


def _bus_flags(parser: argparse.ArgumentParser) -> None:
    """Each flag overrides the [head] key of the same name in the configuration."""
    parser.add_argument("--port", help="serial port (head.port, default /dev/ttyUSB0)")
    parser.add_argument("--baud", type=int, help="baud rate (head.baud, default 1000000)")
    parser.add_argument("--protocol", type=float, choices=(1.0, 2.0), help="head.protocol")
    parser.add_argument("--model", choices=MODELS, help="servo model of both joints")
    parser.add_argument("--pan-id", type=int, help="head.pan_id (default 1)")
    parser.add_argument("--tilt-id", type=int, help="head.tilt_id (default 2)")
    add_common(parser)


def head_from(args: argparse.Namespace) -> DynamixelHead:
    from app.config import load_config, set_value
    from app.devices import build_head

    config = load_config(args.config)
    overrides = {
        "head.kind": "dynamixel",
        "head.port": args.port,
        "head.baud": args.baud,
        "head.protocol": args.protocol,
        "head.pan_id": args.pan_id,
        "head.tilt_id": args.tilt_id,
    }
    if args.protocol == 2.0 and args.model is None:
        args.model = "XL430-W250"
    if args.model is not None:
        overrides["head.pan_model"] = overrides["head.tilt_model"] = args.model
    for key, value in overrides.items():
        if value is not None:
            set_value(config, key, value)
    return build_head(config)


def _check(args: argparse.Namespace) -> int:
    from hardware.protocols import DeviceError

    head = head_from(args)
    try:
        head.open()
        for info in head.check():
            print(
                f"{info.joint}: id {info.id}, {info.model} (model number {info.model_number}), "
                f"firmware {info.firmware}, at {info.position_deg:.1f} deg"
            )
    except DeviceError as err:
        print(f"eva head check: {err}")
        return EXIT_FAILED
    finally:
        head.close()
    return 0


def _move(args: argparse.Namespace) -> int:
    from hardware.protocols import DeviceError, HeadPose

    head = head_from(args)
    try:
        head.open()
        head.set_torque(True)
        goal = head.limits.clamp(HeadPose(args.pan, args.tilt))
        head.move_to(goal)
        time.sleep(1.0)
        pose = head.position()
        print(f"goal {goal.pan:.1f} {goal.tilt:.1f}, now at {pose.pan:.1f} {pose.tilt:.1f}")
    except DeviceError as err:
        print(f"eva head move: {err}")
        return EXIT_FAILED
    finally:
        head.close()
    return 0
