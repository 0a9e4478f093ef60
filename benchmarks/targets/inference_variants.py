"""Inference settings side by side: pose recalls and time per image of several InferenceConfigs.

Usage: .venv/bin/python -m benchmarks.targets.inference_variants [--object gadget] [--rounds 2]
       [--seed S] [--set NAME=VALUE ...] --variant "rematch.pool=0" --variant ""
       [--variant "pnp.refine_error='reprojection'" ...] [--json PATH]

Each ``--variant`` is a comma-separated list of ``NAME=VALUE`` overrides of the full profile's
`InferenceConfig` (VALUE a Python literal; ``""`` is the profile itself; a dotted NAME reaches
the PnP settings, ``pnp.iterations=500``). Loads (or trains) the
object's full-profile models, builds the feature cloud once, and estimates every test image's pose
with each variant, with the mask head's masks and with the dataset's (``--seed``: the models of
another seed, trained if not cached, as ``benchmarks.targets.stage2 --seed`` caches them;
``--set``: a Stage2Config field of the models to load, as ``benchmarks.targets.stage2 --set``
trains them). The variants
alternate for ``--rounds`` rounds so that the machine's drifting load hits all alike (the recalls
repeat exactly, RANSAC being seeded; the times do not). Prints ADD / ADD-S recall on clean and
occluded views, AR on clean views, the clean views' median depth error (mm; positive: placed too
far; reads the ground-truth poses) and the median ms per image by step. Asserts nothing.

JSON figures: ``object``, ``seed``, ``cloud_points``, ``variants`` (each label's overrides), and
``rows``, one per (round, variant, masks): ``round``, ``variant``, ``masks`` (``mask_head`` or
``dataset``), ``add_clean``, ``add_occluded``, ``adds_clean``, ``adds_occluded``, ``ar_clean``,
``median_depth_error_mm`` and ``ms_per_image`` (the median ms of every step).
"""

import argparse
import dataclasses

import numpy as np

from benchmarks.common import (
    add_json_option,
    add_model_options,
    apply_overrides,
    model_config,
    save_json,
    trained_run,
)
from nerffeat_lite.evaluation.pose_scoring import evaluate_poses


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
    add_json_option(parser)
    args = parser.parse_args()
    config = model_config(args, parser)
    variants = {
        text or "(profile)": apply_overrides(config.inference, split_assignments(text), parser)
        for text in args.variant
    }
    root, obj_id, run = trained_run(config, args.object)
    print(
        f"{args.object}, seed {config.seed}: {len(run.cloud.points)} cloud points; recalls clean / "
        "occluded; median depth error (mm, + too far) of the clean views"
    )
    rows = []
    for round_ in range(1, args.rounds + 1):
        print(f"round {round_}")
        for label, inference in variants.items():
            estimator = dataclasses.replace(run, inference=inference).estimator
            for masks, key, gt_mask in (
                ("mask head", "mask_head", False),
                ("dataset", "dataset", True),
            ):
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
                rows.append(
                    {
                        "round": round_,
                        "variant": label,
                        "masks": key,
                        "add_clean": clean["add_recall"],
                        "add_occluded": occluded["add_recall"],
                        "adds_clean": clean["adds_recall"],
                        "adds_occluded": occluded["adds_recall"],
                        "ar_clean": clean["ar"],
                        "median_depth_error_mm": np.median(depth_errors),
                        "ms_per_image": steps,
                    }
                )
    figures = {
        "object": args.object,
        "seed": config.seed,
        "cloud_points": len(run.cloud.points),
        "variants": {text or "(profile)": split_assignments(text) for text in args.variant},
        "rows": rows,
    }
    save_json("targets.inference_variants", figures, args)


if __name__ == "__main__":
    main()
