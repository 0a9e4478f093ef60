"""Inference targets: ADD recall on clean and occluded test views, and time per image.

Usage: .venv/bin/python benchmarks/inference.py [--object gadget] [--threads N] [--spacing S ...]
       [--set NAME=VALUE ...]   (an InferenceConfig field, e.g. --set max_matches=200) [--seed S]

Loads (or trains) the full-profile stage 1 and stage 2 of the object, builds the feature cloud and
estimates the pose of every test image from its RGB (mask predicted by the U-Net), from RGB with
the dataset's visible mask, and from RGB-D. Prints ADD / ADD-S recall at 0.1 d, AR over MSSD and
MSPD, and the median time per image by step (mask, CNN, matching, PnP), for each cloud spacing
given; ``--seed`` picks the models of another seed (trained if not cached, as
`benchmarks/stage2.py --seed` caches them). Prints figures; asserts nothing.
"""

import argparse
import dataclasses

import numpy as np
import torch
from overrides import add_set_option, apply_overrides

from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.evaluation.pose_scoring import evaluate_poses
from nerffeat_lite.inference.estimator import InferenceConfig, PoseEstimator
from nerffeat_lite.stage2.artifacts import stage2_model
from nerffeat_lite.stage2.evaluate import feature_cloud
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.views import load_views

TARGETS = {"add_clean": 0.95, "add_occluded": 0.70, "ms_per_image": 35.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--spacing", type=float, nargs="+", default=None)
    parser.add_argument("--seed", type=int, default=None, help="the profile's seed if omitted")
    add_set_option(parser, InferenceConfig)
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
    model, _ = stage2_model(root, obj_id, config.stage1, config.stage2, seed=config.seed)
    views = load_views(root, obj_id, config.stage2.crop_size, segment=False)
    surfaces = surface_maps(model.stage1, views, config.stage2.surface_samples)
    print(f"{args.object}: {torch.get_num_threads()} threads")
    for spacing in args.spacing or [inference.cloud_spacing]:
        cloud = feature_cloud(model, surfaces, spacing)
        estimator = PoseEstimator(
            model, cloud, dataclasses.replace(inference, cloud_spacing=spacing)
        )
        print(f"\ncloud spacing {spacing}: {len(cloud.points)} points")
        for name, gt_mask, depth in (
            ("RGB", False, False),
            ("RGB, dataset mask", True, False),
            ("RGB-D", False, True),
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


if __name__ == "__main__":
    main()
