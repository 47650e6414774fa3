"""``glovebox release``: let the robot's held trajectory go on (a HoldRelease on ``<ns>/robot/release``). A robot
node with ``hold_at`` set (``--set robot.hold_at='"approach"'``) holds each trajectory at the start of that segment
until released or stopped (``glovebox stop``); a release sent before it got there lets it through."""

from __future__ import annotations

import argparse


def register(commands, bench) -> None:
    p = commands.add_parser("release", help="let the robot's held trajectory go on", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    from nodes.clients.operator_client import add_operator_args

    add_operator_args(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from msgs import keys
    from msgs.codec import encode
    from msgs.robot import HoldRelease
    from nodes.clients.operator_client import OperatorClient

    with OperatorClient.from_args(args) as client:
        release = HoldRelease(header=client.header(), by=client.by)
        client.session.put(keys.robot_release(client.ns), encode(release))
    print(f"release sent as {release.by}")
    return 0
