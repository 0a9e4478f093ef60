"""A continuous symmetry found in the feature cloud, used at inference (a prototype, no labels).

Usage: .venv/bin/python benchmarks/orbit_pool.py [--object ring] [--angles 72] [--copies 24]
       [--iterations 10000]

The axis comes from the learned cloud alone (`symmetry_axis.py`: feature twins far apart). Each
pixel's best matches are then replaced by their orbit about that axis, ``--angles`` rotations:
re-matching (`nerffeat_lite.rematch`) chooses, per pixel, the rotation that its reprojection agrees
with, so the pixels of one image settle on one configuration; and optionally PnP-RANSAC pairs each
pixel with ``--copies`` rotations of its best match (``InferenceConfig.candidates`` > 1 turns
the pairing on, here with orbit copies instead of separated matches). Prints ADD-S recall on clean
/ occluded views and AR_MSSD on clean views, with the mask head's masks and the dataset's, for the
profile, the orbit pool, the profile's 6 separated candidates (notebook 05), and the orbit pool
with 6 separated candidates or with orbit copies. A prototype measured before it goes into the
package; asserts nothing.
"""

import argparse
import dataclasses

import cv2
import numpy as np
from symmetry_axis import feature_twins, fit_axis
from trained import model_and_cloud

from nerffeat_lite.config import preset
from nerffeat_lite.inference import PoseEstimator, object_points
from nerffeat_lite.pose_eval import evaluate_poses


def orbit(points: np.ndarray, axis: np.ndarray, on_axis: np.ndarray, count: int) -> np.ndarray:
    """``(..., 3)`` points -> ``(..., count, 3)`` their rotations about the axis, evenly spaced."""
    angles = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    rotations = np.stack([cv2.Rodrigues(axis * angle)[0] for angle in angles])
    return np.einsum("aij,...j->...ai", rotations, points - on_axis) + on_axis


class OrbitEstimator(PoseEstimator):
    """`PoseEstimator` whose re-matching pool is the orbit of each pixel's two best matches and,
    with ``orbit_copies``, whose PnP candidates are rotations of its best match."""

    def __init__(self, *args, axis, on_axis, angles, orbit_copies=0, **kwargs):
        super().__init__(*args, **kwargs)
        self.axis, self.on_axis = axis, on_axis
        self.angles, self.orbit_copies = angles, orbit_copies

    def match_pool(self, features, k):
        best = super().match_pool(features, 2)
        return orbit(best, self.axis, self.on_axis, self.angles).reshape(len(best), -1, 3)

    def candidate_points(self, features):
        if not self.orbit_copies:
            return super().candidate_points(features)
        best = super().match_pool(features, 1)[:, 0]
        copies = orbit(best, self.axis, self.on_axis, self.orbit_copies)
        return np.repeat(np.arange(len(best)), self.orbit_copies), copies.reshape(-1, 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="ring")
    parser.add_argument("--angles", type=int, default=72)
    parser.add_argument("--copies", type=int, default=24)
    parser.add_argument("--iterations", type=int, default=10000)
    args = parser.parse_args()
    config = preset("full")
    root, obj_id, model, cloud = model_and_cloud(config, args.object)
    points = object_points(model.stage1, cloud.points)
    axis, on_axis, singular = fit_axis(*feature_twins(points, cloud.features.numpy(), 0.3, 0.5))
    print(f"{args.object}: axis {np.round(axis, 3).tolist()}, singular values {singular.round(2)}")
    inference = config.inference
    separated = dataclasses.replace(
        inference, candidates=6, pnp=dataclasses.replace(inference.pnp, iterations=5000)
    )
    copies = dataclasses.replace(
        inference, candidates=2, pnp=dataclasses.replace(inference.pnp, iterations=args.iterations)
    )
    orbit_args = {"axis": axis, "on_axis": on_axis, "angles": args.angles}
    variants = {
        "profile": PoseEstimator(model, cloud, inference),
        "orbit pool": OrbitEstimator(model, cloud, inference, **orbit_args),
        "6 separated candidates": PoseEstimator(model, cloud, separated),
        "orbit pool + 6 separated": OrbitEstimator(model, cloud, separated, **orbit_args),
        f"orbit pool + {args.copies} orbit copies": OrbitEstimator(
            model, cloud, copies, orbit_copies=args.copies, **orbit_args
        ),
    }
    print(f"{'ADD-S clean / occluded, AR_MSSD clean':40s} {'mask head':>22} {'dataset masks':>22}")
    for name, estimator in variants.items():
        cells = []
        for gt_mask in (False, True):
            summary = evaluate_poses(
                estimator, root, obj_id, gt_mask=gt_mask, progress=False
            ).summary
            cells.append(
                f"{summary['clean']['adds_recall']:.2f} / {summary['occluded']['adds_recall']:.2f}"
                f"  {summary['clean']['ar_mssd']:.2f}"
            )
        print(f"{name:40s} {cells[0]:>22} {cells[1]:>22}", flush=True)


if __name__ == "__main__":
    main()
