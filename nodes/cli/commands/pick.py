"""``glovebox pick``: plan a grasp, plan the pick motion and carry it out — in this process on the simulated arm
(``--local``: from home, stepped at the trajectory's sample period, not in real time) or by asking the running
pipeline (its planner for the grasp, then its executor, which moves the robot node in real time).

    glovebox pick --local --object small_can --at 0.45 0.1 [--yaw DEG] [--obstacle "box 0.4 0 0 0.05 0.05 0.4"]
                  [--json]
    glovebox pick --object small_can --at 0.45 0.1          # the running pipeline's executor

JSON: ``success``, ``reason``, ``plan`` (the ``glovebox plan --json`` object), ``trajectory`` {``joint_names``,
``points`` [{``t`` s, ``q`` [7] rad}], ``segments`` [{``name``, ``start``, ``end``}]} (null without one),
``outcome`` {reason, detail, robot_reason, duration_s, segment, final_q, held, held_pose}, ``timing_ms`` {plan,
motion, execute, total}. Obstacle SPEC as in ``glovebox ik --obstacle``: 'cylinder X Y Z R H', 'bowl X Y Z R H',
'box X Y Z DX DY DZ [YAW]'. Exit status: 0 picked, 1 not (the reason is printed), 2 for a malformed command.
"""

from __future__ import annotations

import argparse
import sys


def register(commands, bench) -> None:
    p = commands.add_parser("pick", help="plan a grasp and its motion, and carry it out (simulated arm or pipeline)",
                            description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--object", metavar="NAME", required=True, help="catalog object (small_can, large_bowl, ...)")
    p.add_argument("--at", type=float, nargs=2, required=True, metavar=("X", "Y"),
                   help="base centre on the floor, robot base frame (m)")
    p.add_argument("--yaw", type=float, default=0.0, metavar="DEG", help="yaw about the vertical (degrees)")
    p.add_argument("--obstacle", action="append", default=[], metavar="SPEC",
                   help="another object in the way (repeatable), as for `glovebox ik --obstacle`")
    p.add_argument("--local", action="store_true", help="plan and execute in this process on the simulated arm")
    p.add_argument("--physics", action="store_true",
                   help="with --local: execute in the MuJoCo world (robots/physics/) as the physics robot node and the "
                   "executor do: the fingers stall on the object, a stall pattern not the planned object's aborts "
                   "(the hand opens, the arm backs off), the lift and a 2 s hold say whether the grasp holds "
                   "(outcome: held, lift_height_m, slip_m, stall_check, ...)")
    p.add_argument("--mass", type=float, metavar="KG", help="with --physics: the target object's mass (kg)")
    p.add_argument("--friction", type=float, metavar="MU",
                   help="with --physics: the target object's friction coefficient against the fingertips")
    p.add_argument("--json", action="store_true", help="print the whole outcome as JSON")
    from nodes.clients.planner_client import add_client_args

    add_client_args(p)
    p.set_defaults(handler=run, timeout=90.0)


def run(args: argparse.Namespace) -> int:
    import msgspec

    from nodes.cli.commands.ik import _obstacle
    from planner.grasp_requests import catalog_object, grasp_request

    obstacles = [_obstacle(spec, i) for i, spec in enumerate(args.obstacle)]
    request = grasp_request(catalog_object(args.object, args.at[0], args.at[1], args.yaw), obstacles=obstacles,
                            sender="")
    if (args.mass is not None or args.friction is not None) and not args.physics:
        print("glovebox pick: --mass and --friction need --physics", file=sys.stderr)
        return 2
    if args.physics and not args.local:
        print("glovebox pick: --physics runs in this process: add --local (a pipeline's physics robot is its robot "
              "node with source = \"physics\")", file=sys.stderr)
        return 2
    if args.local:
        from planner.motion.pick_run import run_local_pick

        physics = None
        if args.physics:
            from robots.physics.materials import load_object_physics, validate_physics

            base = load_object_physics()[args.object]
            physics = {args.object: validate_physics(args.object, base.mass_kg if args.mass is None else args.mass,
                                                     base.friction if args.friction is None else args.friction)}
        outcome = run_local_pick(msgspec.structs.replace(request, header=msgspec.structs.replace(
            request.header, sender="pick-cli")), physics=physics).to_json_object()
    else:
        from nodes.clients.executor_client import ask_pipeline_to_pick

        outcome = ask_pipeline_to_pick(request, args)
    try:
        if args.json:
            sys.stdout.write(msgspec.json.encode(outcome).decode() + "\n")
        else:
            print(describe(args.object, outcome))
        sys.stdout.flush()
    except BrokenPipeError:
        sys.stderr.close()
    return 0 if outcome["success"] else 1


def describe(name: str, outcome: dict) -> str:
    """One line per stage: the verdict, the trajectory's segments, the timings."""
    o = outcome["outcome"]
    lines = [f"{name}: {'PICKED' if outcome['success'] else 'NOT PICKED'} — {outcome['reason']}: {o['detail']}"]
    t = outcome["trajectory"]
    if t:
        points = t["points"]
        parts = ", ".join(f"{s['name']} {points[s['end']]['t'] - points[s['start']]['t']:.2f} s" for s in t["segments"]
                          if s["end"] > s["start"] or s["name"] == "close")
        lines.append(f"  trajectory  {len(points)} points, {points[-1]['t']:.2f} s: {parts}")
    if o.get("physics_engine"):
        lines.append(f"  physics     {o['physics_engine']}")
    if o.get("held_pose"):
        lines.append("  object now  at ({:.3f}, {:.3f}, {:.3f}) m, held: {}".format(*o["held_pose"]["position"],
                                                                                    o.get("held", "")))
    lines.append("  timing      " + ", ".join(f"{k} {v:.0f} ms" for k, v in outcome["timing_ms"].items()))
    return "\n".join(lines)
