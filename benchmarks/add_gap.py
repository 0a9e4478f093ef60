"""Why ADD trails ADD-S and RGB-D: the pose error split into rotation, image plane and depth.

Usage: .venv/bin/python benchmarks/add_gap.py [--object gadget] [--predicted-masks]

Loads (or trains) the full-profile models of the object, estimates the pose of every clean test
view (the dataset's visible mask unless ``--predicted-masks``) and prints per view: ADD / d, ADD-S
/ d, the rotation error, the translation error across and along the optical axis, and the
least-squares scale of the inlier matches, i.e. how much wider the true projections of the matched
cloud points spread about their centroid than the pixels they were matched to (1 for exact matches;
above 1 pushes PnP's estimate away from the camera). Then the correlation of that scale with the
relative depth error, and the signed distance of the feature cloud to the true surface (mean over
its points, along the mesh normal, + outside), which would bias every view alike. Reads the CAD
model (an evaluation-only script). Prints figures; asserts nothing.
"""

import argparse

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from trained import model_and_cloud

from data_synth import make_object
from nerffeat_lite.bop.models import load_models_info
from nerffeat_lite.config import preset
from nerffeat_lite.evaluation.pose_scoring import evaluate_poses
from nerffeat_lite.inference.estimator import PoseEstimator


def spread_scale(pixels: np.ndarray, projections: np.ndarray) -> float:
    """Least-squares ``s`` with ``projections - mean ~ s (pixels - mean)``."""
    a, b = pixels - pixels.mean(0), projections - projections.mean(0)
    return float((a * b).sum() / (a * a).sum())


def signed_surface_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distance of each point to a dense surface sample of the mesh, signed by the normal there."""
    samples, faces = trimesh.sample.sample_surface(mesh, 400_000, seed=0)
    _, nearest = cKDTree(samples).query(points)
    offsets = points - samples[nearest]
    return np.einsum("ij,ij->i", offsets, mesh.face_normals[faces[nearest]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--predicted-masks", action="store_true")
    args = parser.parse_args()
    config = preset("full")
    obj = make_object(args.object)
    root, _, model, cloud = model_and_cloud(config, args.object)
    estimator = PoseEstimator(model, cloud, config.inference)
    evaluation = evaluate_poses(
        estimator, root, obj.obj_id, gt_mask=not args.predicted_masks, progress=False
    )
    diameter = load_models_info(root)[obj.obj_id].diameter
    print(f"{args.object}, clean views, {'predicted' if args.predicted_masks else 'dataset'} masks")
    header = ("ADD/d", "ADD-S/d", "rot deg", "xy mm", "z mm", "z/z", "scale")
    print(" ".join(f"{name:>7}" for name in header))
    scales, depth_errors = [], []
    for k in evaluation.part("clean"):
        frame, prediction, errors = (
            evaluation.frames[k],
            evaluation.predictions[k],
            evaluation.errors[k],
        )
        if not prediction.success:
            print("  no pose")
            continue
        truth, pose = frame.T_m2c, prediction.pose
        cosine = (np.trace(pose[:3, :3].T @ truth[:3, :3]) - 1.0) / 2.0
        rotation = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
        shift = pose[:3, 3] - truth[:3, 3]
        K = prediction.crop.intrinsics(frame.K)
        camera = prediction.points @ truth[:3, :3].T + truth[:3, 3]
        projections = (camera @ K.T)[:, :2] / camera[:, 2:]
        inliers = prediction.inliers
        scale = spread_scale(prediction.pixels[inliers], projections[inliers])
        scales.append(scale)
        depth_errors.append(shift[2] / truth[2, 3])
        values = (errors.add / diameter, errors.adds / diameter, rotation)
        values += (np.hypot(shift[0], shift[1]), shift[2], depth_errors[-1], scale)
        cells = [f"{value:7.2f}" for value in values[:5]] + [f"{v:7.3f}" for v in values[5:]]
        print(" ".join(cells))
    correlation = np.corrcoef(scales, depth_errors)[0, 1]
    print(
        f"match scale: median {np.median(scales):.3f}, range {min(scales):.3f}-{max(scales):.3f}; "
        f"correlation with the relative z error {correlation:.2f}"
    )
    distances = signed_surface_distance(obj.mesh, estimator.cloud_points.astype(np.float64))
    print(
        f"feature cloud: {len(distances)} points, signed distance to the true surface mean "
        f"{distances.mean():.2f} mm, median {np.median(distances):.2f} mm (+ = outside)"
    )


if __name__ == "__main__":
    main()
