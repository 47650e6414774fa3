"""The ``glovebox`` command. Each subcommand lives in its own module under ``nodes/cli/commands/`` and
registers itself there; this file only collects them, so adding a command never edits this file.

A command module defines ``register(commands, bench)``: ``commands`` is the top-level subparsers
action, ``bench`` the one under ``glovebox bench``. Each parser sets ``handler=fn`` with
``fn(args) -> int`` (the exit code). Heavy imports belong inside the handler so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

import nodes.cli.commands
from msgs.errors import GloveboxError

DESCRIPTION = """\
glovebox: shape-primitive grasp planning for a Motoman SIA5D with a Robotiq 3-finger gripper inside
a nuclear glovebox. Run the whole simulated pipeline with `glovebox launch`; plan one grasp with
`glovebox plan --local --object small_can --at 0.45 0.1`; see `glovebox COMMAND --help`."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="glovebox", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action=_VersionAction,
                        help="the version, the install lock's identity and whether this environment equals it, and "
                        "the versions of the engines results depend on (MuJoCo, ...)")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    bench_parser = commands.add_parser("bench", help="benchmarks against peers and anchors (ik, planner, ...)")
    bench = bench_parser.add_subparsers(dest="bench", metavar="WHAT")
    bench_parser.set_defaults(handler=lambda args: _missing(bench_parser))
    for info in sorted(pkgutil.iter_modules(nodes.cli.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"nodes.cli.commands.{info.name}")
        module.register(commands, bench)
    return parser


class _VersionAction(argparse.Action):
    """``--version``: computed only when asked (it reads every installed distribution's metadata)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from nodes.cli.install_lock import version_text

        print(version_text())
        parser.exit()


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        return _missing(parser)
    try:
        return int(handler(args) or 0)
    except GloveboxError as exc:
        print(f"glovebox {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"glovebox {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`glovebox info … | head`): not an error of ours; keep Python from
        # complaining again when it flushes stdout at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
