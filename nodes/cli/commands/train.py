"""`glovebox train`: train perception's object models on simulated views, write the model file, and fit
the confidence calibration for that model beside it (so a retrain never leaves a stale calibration)."""

from __future__ import annotations

import argparse


def register(commands, bench) -> None:
    p = commands.add_parser("train", help="train perception's object models on simulated Kinect views and "
                                          "recalibrate their confidence")
    p.add_argument("--scenes", type=int, default=600,
                   help="random training scenes (4 objects each; default 600, about 160 views per class with the "
                        "distractors; 400 for as many with --no-distractors)")
    p.add_argument("--distractors", action=argparse.BooleanOptionalAction, default=True,
                   help="train on the training distractors (perception/scenes/distractors.toml) as negative "
                        "classes, answered unknown (default; the committed model is trained so); "
                        "--no-distractors trains on the catalog only. The calibration-only distractors are "
                        "never trained on (docs/design.md §8)")
    p.add_argument("--seed", type=int, default=1000, help="first scene seed (evaluation uses seeds from 0)")
    p.add_argument("--out", default=None, help="model file to write (default: perception/model.npz); its "
                                               "calibration goes beside it as <stem>_calibration.json")
    p.add_argument("--calibration-scenes", type=int, default=150,
                   help="held-out hard scenes the confidence calibration is fitted on (default 150, at least 10)")
    p.set_defaults(handler=_run)


def _run(args) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from msgs.errors import GloveboxError
    from perception.classifier import DEFAULT_MODEL_PATH
    from perception.confidence import calibration_path_for
    from perception.training import fit_confidence_calibration, train_models

    if args.scenes < 3:
        raise GloveboxError("--scenes must be at least 3")
    if args.calibration_scenes < 10:
        raise GloveboxError("--calibration-scenes must be at least 10 (a model is always recalibrated)")
    out = Path(args.out) if args.out else DEFAULT_MODEL_PATH
    with tqdm(total=args.scenes, desc="training views", unit="scene") as bar:
        models = train_models(args.scenes, args.seed, out, progress=bar.update, distractors=args.distractors)
    counts = {lab: int((models.view_label == i).sum()) for i, lab in enumerate(models.labels)}
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB): {len(models.view_label)} views; " +
          ", ".join(f"{k} {v}" for k, v in counts.items()))
    cal_path = calibration_path_for(out)
    with tqdm(total=args.calibration_scenes, desc="calibration scenes", unit="scene") as bar:
        cal = fit_confidence_calibration(args.calibration_scenes, out_path=cal_path, progress=bar.update,
                                         model_path=out)
    print(f"wrote {cal_path}: fitted on {cal.samples} classifier labels ({cal.positives} right); "
          f"open-set check passes {100 * cal.pass_rate_right:.1f} % of right and {100 * cal.pass_rate_wrong:.1f} % "
          f"of wrong labels (Laplace-smoothed)")
    return 0
