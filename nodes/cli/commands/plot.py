"""``glovebox plot FILE.mcap --out scene.png [--frame N]``: one frame of a recording as a picture.

Top view and side view of the glovebox with the depth cloud, each identified object as its primitive,
each grasp plan's approach (blue) and grasp (red) arrows and the arm at the grasp; an object without a
grasp is outlined in red with the reason (thesis figures 5.8–5.10); each recorded pick's outcome (held or not,
and why) at the end of its TCP path. What to draw is read by
``recordings.scene_loading``; the drawing is ``recordings.scene_drawing``.
"""

from __future__ import annotations

import argparse


def register(commands, bench) -> None:
    p = commands.add_parser(
        "plot", help="draw one frame of a recording (objects, grasp arrows, arm) to a PNG",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  glovebox plot run.mcap --out scene.png            # the latest frame with objects\n"
               "  glovebox plot run.mcap --out first.png --frame 0    # the first object list")
    p.add_argument("file", metavar="FILE.mcap", help="a recording (glovebox launch --record, glovebox record)")
    p.add_argument("--out", default="scene.png", metavar="FILE.png", help="where to write the PNG (default scene.png)")
    p.add_argument("--frame", type=int, default=None, metavar="N",
                   help="which object list (0 = the first, -1 = the last; default: the latest with objects)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from recordings.scene_drawing import FIGURE_SIZE_PX, plot_recording

    scene = plot_recording(args.file, args.out, args.frame)
    print(f"frame {scene.frame} of {scene.frames} (t = {scene.time_s:.2f} s): "
          f"{len(scene.objects.objects)} object(s)")
    for i, o in enumerate(scene.objects.objects):
        plan = scene.plans.get(i)
        what = ("no plan recorded" if plan is None else
                f"{plan.strategy} grasp, mode {plan.mode}" if plan.success else f"no grasp: {plan.reason}")
        print(f"  {o.label} at ({o.position[0]:.3f}, {o.position[1]:.3f}) m: {what}")
    for outcome in scene.outcomes:
        print(f"  pick {outcome.summary()}")
    print(f"figure: {args.out} ({FIGURE_SIZE_PX[0]} x {FIGURE_SIZE_PX[1]} px)")
    return 0
