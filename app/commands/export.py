"""`eva export bag`: a recorded session as a rosbag2 (MCAP) for ROS 2's tools."""

from __future__ import annotations

import argparse

from app.cli import Commands, add_common


def register(cli: Commands) -> None:
    export = cli.top.add_parser("export", help="write a recorded session in another format")
    formats = export.add_subparsers(dest="format", required=True, metavar="FORMAT")
    bag = formats.add_parser("bag", help="as a rosbag2 (MCAP): ros2 bag, Foxglove")
    bag.add_argument("session", metavar="SESSION", help="a folder written by eva run --record")
    bag.add_argument("out", metavar="OUT", help="the bag folder to write (must not exist)")
    bag.add_argument(
        "--namespace", default="/eva", help="of the topics, as ros.namespace (default /eva)"
    )
    add_common(bag)
    bag.set_defaults(handler=_bag)


def _bag(args: argparse.Namespace) -> int:
    from app.ros.bag import export_bag

    counts = export_bag(args.session, args.out, args.namespace)
    for topic, count in sorted(counts.items()):
        print(f"{topic}: {count} messages")
    print(f"wrote {args.out}")
    return 0
