"""``glovebox bench pick``: does the product's pick hold in physics? Every trial is what ``glovebox pick --local
--physics`` runs (the planned trajectory from home on the physics robot, the stall-pattern check, the 2 s hold and
the executor's judgement). Random placements of every catalog object alone (held and robust-held: re-run with the
object 3 mm off, turned 3° and 20 % less friction) and in scenes of 3–6 objects, first-feasible against
``--ranked``, the thesis's §6.2.1 misidentification table, the kinematic arm's verdict on the same trajectories
(a 2 × 2 table and the disagreements), the MuJoCo version, the real-time factor and a PNG of the rates by object.
See planner/benchmarks/pick.py for the method."""

from __future__ import annotations

import argparse
import sys


def register(commands, bench) -> None:
    p = bench.add_parser("pick", description=__doc__,
                         help="the product's pick in physics: held, robust-held, clutter, ranked, misidentified")
    p.add_argument("--n", type=int, default=300, help="single-object trials, spread over the objects (default 300)")
    p.add_argument("--clutter", type=int, default=-1, metavar="N", help="clutter trials (default n / 3)")
    p.add_argument("--ranked", action="store_true", help="also run the single placements with the ranked grasp")
    p.add_argument("--misidentified", type=int, default=0, metavar="K",
                   help="§6.2.1: K trials per (actual, planned-as) pair of compatible objects (default 0: off)")
    p.add_argument("--objects", nargs="+", default=[], metavar="NAME", help="only these catalog objects")
    p.add_argument("--no-robust", action="store_true", help="do not re-run the held picks perturbed")
    p.add_argument("--no-stall-check", action="store_true", help="do not abort on a stall-pattern mismatch")
    p.add_argument("--seed", type=int, default=12)
    p.add_argument("--png", metavar="FILE", default="", help="write a PNG of the held and robust-held rates by object")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--no-progress", action="store_true", help="no per-trial lines on stderr")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import msgspec

    from planner.benchmarks.pick import PickBenchOptions, success_png
    from planner.benchmarks.pick import run as run_bench

    options = PickBenchOptions(n=args.n, clutter_n=args.clutter, ranked=args.ranked,
                               misidentified_per_pair=args.misidentified, objects=args.objects,
                               robust=not args.no_robust, check_stall=not args.no_stall_check, seed=args.seed)
    report = run_bench(options, progress=not args.no_progress)
    if args.png:
        success_png(report, args.png)
    sys.stdout.write((msgspec.json.encode(report).decode() if args.json else report.table()) + "\n")
    return 0
