"""Inference targets: ADD recall on clean and occluded test views, and time per image.

Usage: .venv/bin/python -m benchmarks.targets.inference [--object gadget] [--threads N]
       [--spacing S ...] [--seed S] [--json PATH]
       [--set NAME=VALUE ...]   (an InferenceConfig field, e.g. --set matching.max_matches=200)

Loads (or trains) the full-profile stage 1 and stage 2 of the object, builds the feature cloud and
estimates the pose of every test image from its RGB (mask predicted by the U-Net), from RGB with
the dataset's visible mask, and from RGB-D. Prints ADD / ADD-S recall at 0.1 d, AR over MSSD and
MSPD, and the median time per image by step (mask, CNN, matching, PnP), for each cloud spacing
given; ``--seed`` picks the models of another seed (trained if not cached, as
``benchmarks.targets.stage2 --seed`` caches them). Prints figures; asserts nothing.

JSON figures: ``object``, ``targets``, and ``rows``, one per (cloud spacing, input): ``spacing``,
``cloud_points``, ``input`` (``rgb``, ``rgb_dataset_mask`` or ``rgbd``), ``add_clean``,
``add_occluded``, ``adds_clean``, ``ar_clean`` and ``ms_per_image`` (the median ms of each step).
"""

import argparse
import dataclasses

import numpy as np
import torch

from benchmarks.common import add_json_option, add_set_option, apply_overrides, save_json
from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.evaluation.pose_scoring import evaluate_poses
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.pipeline import fit

TARGETS = {"add_clean": 0.95, "add_occluded": 0.70, "ms_per_image": 35.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--spacing", type=float, nargs="+", default=None)
    parser.add_argument("--seed", type=int, default=None, help="the profile's seed if omitted")
    add_set_option(parser, InferenceConfig)
    add_json_option(parser)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    config = preset("full")
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    inference = config.inference
    inference = apply_overrides(inference, args.set, parser)
    root = synthetic_dataset(config.data)
    obj_id = make_object(args.object).obj_id
    print(f"{args.object}: {torch.get_num_threads()} threads")
    rows = []
    for spacing in args.spacing or [inference.cloud_spacing]:
        settings = dataclasses.replace(inference, cloud_spacing=spacing)
        run = fit(
            root,
            obj_id,
            config=dataclasses.replace(config, inference=settings),
            seed=config.seed,
            cache=True,
        )
        estimator = run.estimator
        print(f"\ncloud spacing {spacing}: {len(run.cloud.points)} points")
        for name, key, gt_mask, depth in (
            ("RGB", "rgb", False, False),
            ("RGB, dataset mask", "rgb_dataset_mask", True, False),
            ("RGB-D", "rgbd", False, True),
        ):
            evaluation = evaluate_poses(
                estimator, root, obj_id, gt_mask=gt_mask, depth=depth, progress=False
            )
            clean, occluded = evaluation.summary["clean"], evaluation.summary["occluded"]
            seconds = [p.seconds for p in evaluation.predictions]
            steps = {k: 1000 * np.median([s.get(k, 0.0) for s in seconds]) for k in seconds[0]}
            print(
                f"  {name:18s} ADD clean {clean['add_recall']:.2f} "
                f"(target {TARGETS['add_clean']}), "
                f"occluded {occluded['add_recall']:.2f} (target {TARGETS['add_occluded']}); "
                f"ADD-S clean {clean['adds_recall']:.2f}; AR clean {clean['ar']:.2f}"
            )
            print(
                "  "
                + " " * 18
                + " ms per image: "
                + ", ".join(f"{k} {v:.1f}" for k, v in steps.items())
                + f" (target total {TARGETS['ms_per_image']:.0f})"
            )
            rows.append(
                {
                    "spacing": spacing,
                    "cloud_points": len(run.cloud.points),
                    "input": key,
                    "add_clean": clean["add_recall"],
                    "add_occluded": occluded["add_recall"],
                    "adds_clean": clean["adds_recall"],
                    "ar_clean": clean["ar"],
                    "ms_per_image": steps,
                }
            )
    save_json("targets.inference", {"object": args.object, "targets": TARGETS, "rows": rows}, args)


if __name__ == "__main__":
    main()
