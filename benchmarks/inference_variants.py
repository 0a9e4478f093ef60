"""Inference settings side by side: pose recalls and time per image of several InferenceConfigs.

Usage: .venv/bin/python benchmarks/inference_variants.py [--object gadget] [--rounds 2] [--seed S]
       [--set NAME=VALUE ...] --variant "rematch_pool=0" --variant ""
       [--variant "pnp.refine_error='reprojection'" ...]

Each ``--variant`` is a comma-separated list of ``NAME=VALUE`` overrides of the full profile's
`InferenceConfig` (VALUE a Python literal; ``""`` is the profile itself; a dotted NAME reaches
the PnP settings, ``pnp.iterations=500``). Loads (or trains) the
object's full-profile models, builds the feature cloud once, and estimates every test image's pose
with each variant, with the mask head's masks and with the dataset's (``--seed``: the models of
another seed, trained if not cached, as `benchmarks/stage2.py --seed` caches them; ``--set``: a
Stage2Config field of the models to load, as `benchmarks/stage2.py --set` trains them). The variants
alternate for ``--rounds`` rounds so that the machine's drifting load hits all alike (the recalls
repeat exactly, RANSAC being seeded; the times do not). Prints ADD / ADD-S recall on clean and
occluded views, AR on clean views, the clean views' median depth error (mm; positive: placed too
far; reads the ground-truth poses) and the median ms per image by step. Asserts nothing.
"""

import argparse

import numpy as np
from overrides import add_model_options, apply_overrides, model_config
from trained import model_and_cloud

from nerffeat_lite.evaluation.pose_scoring import evaluate_poses
from nerffeat_lite.inference.estimator import PoseEstimator


def split_assignments(text: str) -> list[str]:
    """``"a=1,b=(2, 3)"`` -> ``["a=1", "b=(2, 3)"]`` (commas inside brackets stay)."""
    parts, depth, start = [], 0, 0
    for i, char in enumerate(text + ","):
        depth += char in "([{"
        depth -= char in ")]}"
        if char == "," and depth == 0:
            parts.append(text[start:i].strip())
            start = i + 1
    return [part for part in parts if part]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--variant", action="append", required=True)
    add_model_options(parser)
    args = parser.parse_args()
    config = model_config(args, parser)
    variants = {
        text or "(profile)": apply_overrides(config.inference, split_assignments(text), parser)
        for text in args.variant
    }
    root, obj_id, model, cloud = model_and_cloud(config, args.object)
    print(
        f"{args.object}, seed {config.seed}: {len(cloud.points)} cloud points; recalls clean / "
        "occluded; median depth error (mm, + too far) of the clean views"
    )
    for round_ in range(1, args.rounds + 1):
        print(f"round {round_}")
        for label, inference in variants.items():
            estimator = PoseEstimator(model, cloud, inference)
            for masks, gt_mask in (("mask head", False), ("dataset", True)):
                evaluation = evaluate_poses(
                    estimator, root, obj_id, gt_mask=gt_mask, progress=False
                )
                clean, occluded = evaluation.summary["clean"], evaluation.summary["occluded"]
                depth_errors = [
                    p.pose[2, 3] - evaluation.frames[k].T_m2c[2, 3]
                    for k in evaluation.part("clean")
                    if (p := evaluation.predictions[k]).success
                ]
                seconds = [p.seconds for p in evaluation.predictions]
                steps = {k: 1000 * np.median([s.get(k, 0.0) for s in seconds]) for k in seconds[0]}
                shown = ", ".join(f"{k} {v:.1f}" for k, v in steps.items() if v > 0.05)
                print(
                    f"  {label:40s} {masks:9s} ADD {clean['add_recall']:.2f} / "
                    f"{occluded['add_recall']:.2f}  ADD-S {clean['adds_recall']:.2f} / "
                    f"{occluded['adds_recall']:.2f}  AR {clean['ar']:.2f}  "
                    f"dz {np.median(depth_errors):+.1f} | ms: {shown}"
                )


if __name__ == "__main__":
    main()
