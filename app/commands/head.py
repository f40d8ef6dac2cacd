"""`eva head check` and `eva head move PAN TILT`: bring-up of the Dynamixel head."""

from __future__ import annotations

import argparse
import time

from app.cli import EXIT_FAILED, Commands, add_common
from hardware.dynamixel import MODELS, DynamixelHead, JointConfig
from hardware.protocols import DeviceError, HeadPose


def register(cli: Commands) -> None:
    head = cli.top.add_parser("head", help="check and move the Dynamixel head")
    sub = head.add_subparsers(dest="head_command", required=True, metavar="ACTION")
    check = sub.add_parser("check", help="ping both servos, report model, firmware, position")
    _bus_flags(check)
    check.set_defaults(handler=_check)
    move = sub.add_parser("move", help="move the head to PAN TILT degrees")
    move.add_argument("pan", type=float, help="degrees, positive to the left")
    move.add_argument("tilt", type=float, help="degrees, positive up")
    _bus_flags(move)
    move.set_defaults(handler=_move)


def _bus_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", default="/dev/ttyUSB0", help="serial port (/dev/ttyUSB0)")
    parser.add_argument("--baud", type=int, default=1_000_000, help="baud rate (1000000)")
    parser.add_argument("--protocol", type=float, choices=(1.0, 2.0), default=1.0)
    parser.add_argument("--model", choices=tuple(MODELS), default=None, help="servo model")
    parser.add_argument("--pan-id", type=int, default=1)
    parser.add_argument("--tilt-id", type=int, default=2)
    add_common(parser)


def head_from(args: argparse.Namespace) -> DynamixelHead:
    model = args.model or ("AX-12A" if args.protocol == 1.0 else "XL430-W250")
    return DynamixelHead(
        args.port,
        pan=JointConfig(args.pan_id, model, -90.0, 90.0),
        tilt=JointConfig(args.tilt_id, model, -30.0, 30.0),
        baud=args.baud,
        protocol=args.protocol,
    )


def _check(args: argparse.Namespace) -> int:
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
