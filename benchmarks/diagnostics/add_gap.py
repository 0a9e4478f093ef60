"""Why ADD trails ADD-S and RGB-D: the pose error split into rotation, image plane and depth.

Usage: .venv/bin/python -m benchmarks.diagnostics.add_gap [--object gadget] [--predicted-masks]
       [--json PATH]

Loads (or trains) the full-profile models of the object, estimates the pose of every clean test
view (the dataset's visible mask unless ``--predicted-masks``) and prints per view: ADD / d, ADD-S
/ d, the rotation error, the translation error across and along the optical axis, and the
least-squares scale of the inlier matches, i.e. how much wider the true projections of the matched
cloud points spread about their centroid than the pixels they were matched to (1 for exact matches;
above 1 pushes PnP's estimate away from the camera). Then the correlation of that scale with the
relative depth error, and the signed distance of the feature cloud to the true surface (mean over
its points, along the mesh normal, + outside), which would bias every view alike. Reads the CAD
model (an evaluation-only script). Prints figures; asserts nothing.

JSON figures: ``object``, ``masks`` (``predicted`` or ``dataset``), ``views`` (one per clean
view: ``success``, and for a pose ``add_d``, ``adds_d``, ``rot_deg``, ``xy_mm``, ``z_mm``,
``z_rel`` and ``scale``), ``match_scale`` (``median``, ``min``, ``max``),
``scale_depth_correlation`` and ``cloud`` (``points``, ``mean_mm`` and ``median_mm``: the signed
distance to the true surface).
"""

import argparse

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from benchmarks.common import add_json_option, save_json, trained_run
from data_synth import make_object
from nerffeat_lite.bop.models import load_models_info
from nerffeat_lite.config import preset
from nerffeat_lite.evaluation.pose_scoring import evaluate_poses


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
    add_json_option(parser)
    args = parser.parse_args()
    config = preset("full")
    obj = make_object(args.object)
    root, _, run = trained_run(config, args.object)
    estimator = run.estimator
    evaluation = evaluate_poses(
        estimator, root, obj.obj_id, gt_mask=not args.predicted_masks, progress=False
    )
    diameter = load_models_info(root)[obj.obj_id].diameter
    print(f"{args.object}, clean views, {'predicted' if args.predicted_masks else 'dataset'} masks")
    header = ("ADD/d", "ADD-S/d", "rot deg", "xy mm", "z mm", "z/z", "scale")
    print(" ".join(f"{name:>7}" for name in header))
    scales, depth_errors, rows = [], [], []
    for k in evaluation.part("clean"):
        frame, prediction, errors = (
            evaluation.frames[k],
            evaluation.predictions[k],
            evaluation.errors[k],
        )
        if not prediction.success:
            print("  no pose")
            rows.append({"success": False})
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
        names = ("add_d", "adds_d", "rot_deg", "xy_mm", "z_mm", "z_rel", "scale")
        rows.append({"success": True} | dict(zip(names, values, strict=True)))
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
    figures = {
        "object": args.object,
        "masks": "predicted" if args.predicted_masks else "dataset",
        "views": rows,
        "match_scale": {"median": np.median(scales), "min": min(scales), "max": max(scales)},
        "scale_depth_correlation": correlation,
        "cloud": {
            "points": len(distances),
            "mean_mm": distances.mean(),
            "median_mm": np.median(distances),
        },
    }
    save_json("diagnostics.add_gap", figures, args)


if __name__ == "__main__":
    main()
