"""``glovebox bench motion``: transit planning from home over random reachable placements with 0–4 obstacles,
ours against a peer OMPL planner in the same run (success, median/p95 ms, path length and duration against the
straight joint-space line); then whole picks (``--picks``) on random (x, y, yaw) placements of every catalog
object, as ``glovebox pick --local`` runs them: plans, executed picks, failures by reason, and how far each
Cartesian segment (approach, lift, retreat) strays from its line (mm). See planner/benchmarks/motion.py."""

from __future__ import annotations

import argparse
import sys


def register(commands, bench) -> None:
    p = bench.add_parser("motion", help="transit planning success and speed, ours vs a peer planner; whole picks",
                         description=__doc__)
    p.add_argument("--n", type=int, default=200, help="transit: placements with a plan (default 200; 0 skips)")
    p.add_argument("--picks", type=int, default=300,
                   help="whole picks: placements in all, spread evenly over the catalog objects (default 300; 0 skips)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-obstacles", type=int, default=4, help="obstacles per scene, 0..N (default 4)")
    p.add_argument("--peer", default="rrt", help="the peer planner (a key of planner.motion.transit.PLANNERS)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import msgspec

    from planner.benchmarks.motion import MotionBenchOptions, MotionBenchReport, PickBenchOptions, run_picks
    from planner.benchmarks.motion import run as run_bench

    if args.n < 0 or args.picks < 0 or args.n + args.picks == 0:
        print("glovebox bench motion: --n and --picks must be ≥ 0, and not both 0", file=sys.stderr)
        return 2
    if args.n > 0:
        options = MotionBenchOptions(n=args.n, seed=args.seed, max_obstacles=args.max_obstacles, peer=args.peer)
        report = run_bench(options, progress=not args.no_progress)
    else:
        report = MotionBenchReport(planners=[], placements_drawn=0, placements_planned=0)
    if args.picks > 0:
        report.picks = run_picks(PickBenchOptions(n=args.picks, seed=args.seed), progress=not args.no_progress)
    sys.stdout.write((msgspec.json.encode(report).decode() if args.json else report.table()) + "\n")
    return 0
