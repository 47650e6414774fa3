"""``glovebox bench stop``: how fast a stop halts the arm mid-transit, on the joint states
(nodes/benchmarks/stop.py)."""

from __future__ import annotations

import argparse


def register(commands, bench) -> None:
    p = bench.add_parser(
        "stop",
        help="stop latency: a StopCommand mid-transit to the joint state that shows the arm halted",
        description="Runs the robot node (and, unless --no-load, the camera and perception at 30 Hz) as processes, "
        "sends transits and stops each --after S into the motion; reports the time from the stop's publication to "
        "the halting joint state's stamp and to its arrival here, and checks that no joint moves after the halt "
        "and the result says stopped. Target: 100 ms.",
    )
    p.add_argument("--trials", type=int, default=20, help="stops to measure (default 20)")
    p.add_argument("--after", type=float, default=0.5, metavar="S", help="seconds into the transit (default 0.5)")
    p.add_argument("--source", default="kinematic", choices=("kinematic", "physics"),
                   help="the robot source (default kinematic; physics: the MuJoCo arm)")
    p.add_argument("--no-load", action="store_true", help="run the robot node alone (no camera, no perception)")
    p.add_argument("--pipeline", metavar="PIPELINE.toml", help="pipeline file (default: the packaged one)")
    p.add_argument("--log", metavar="FILE", help="write the nodes' output here (default: discarded)")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import msgspec

    from nodes.benchmarks.stop import StopBenchOptions
    from nodes.benchmarks.stop import run as run_bench

    options = StopBenchOptions(trials=args.trials, stop_after_s=args.after, load=not args.no_load, source=args.source,
                               pipeline=args.pipeline, log_path=args.log)
    report = run_bench(options, progress=not args.no_progress)
    if args.json:
        print(msgspec.json.format(msgspec.json.encode(report), indent=2).decode())
    else:
        print(report.table())
    return 0 if report.ok else 1
