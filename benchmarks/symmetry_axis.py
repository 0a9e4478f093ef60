"""Can the learned feature cloud reveal a continuous symmetry axis, without symmetry labels?

Usage: .venv/bin/python benchmarks/symmetry_axis.py [--objects ring gadget] [--far 0.3] [--keep 0.5]

Loads (or trains) each object's full-profile stage 1 and 2 and builds notebook 04's feature cloud
(object frame, mm, through the anchor label). Each cloud point is paired with its "twin": the point
at least ``--far`` cloud extents away whose feature has the largest dot product with its own; the
``--keep`` fraction of pairs with the highest dot product relative to the point's own squared norm
is kept. Under a rotation symmetry about an axis, every twin pair's difference is perpendicular
to the axis, so the axis is the direction least present among the pairs' unit differences (the
last right-singular vector), and it passes through the point closest to all the pairs'
perpendicular bisector planes (least squares). Prints the singular values (a clear gap below the
other two means one shared perpendicular direction: an axis), the axis and its angle to the
continuous symmetry axis of models_info when the object has one (read for this comparison only),
and how well the twins agree in radius about and height along the axis (mm). Asserts nothing.
"""

import argparse

import numpy as np
from trained import model_and_cloud

from nerffeat_lite.bop import load_models_info
from nerffeat_lite.config import preset
from nerffeat_lite.inference import object_points


def feature_twins(points: np.ndarray, features: np.ndarray, far: float, keep: float):
    """``(P, 3)`` points and their twins ``(P, 3)``: the best-matching feature at least ``far``
    extents away, for the ``keep`` fraction of points whose twin matches best."""
    extent = np.ptp(points, axis=0).max()
    scores = features @ features.T
    distance = np.linalg.norm(points[:, None] - points[None], axis=-1)
    scores[distance < far * extent] = -np.inf
    twin = scores.argmax(axis=1)
    relative = scores[np.arange(len(points)), twin] / (features * features).sum(axis=1)
    chosen = relative >= np.quantile(relative, 1.0 - keep)
    return points[chosen], points[twin[chosen]]


def fit_axis(a: np.ndarray, b: np.ndarray):
    """Axis direction, a point on it, and the singular values of the pairs' unit differences."""
    normals = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    _, singular, vt = np.linalg.svd(normals, full_matrices=False)
    axis = vt[-1]
    offsets = (normals * (a + b) / 2).sum(axis=1)
    point, *_ = np.linalg.lstsq(normals, offsets, rcond=None)
    return axis, point - axis * (point @ axis), singular


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["ring", "gadget"])
    parser.add_argument("--far", type=float, default=0.3)
    parser.add_argument("--keep", type=float, default=0.5)
    args = parser.parse_args()
    config = preset("full")
    for name in args.objects:
        root, obj_id, model, cloud = model_and_cloud(config, name)
        infos = load_models_info(root)
        points = object_points(model.stage1, cloud.points)
        a, b = feature_twins(points, cloud.features.numpy(), args.far, args.keep)
        axis, on_axis, singular = fit_axis(a, b)
        radius_a = np.linalg.norm(np.cross(a - on_axis, axis), axis=1)
        radius_b = np.linalg.norm(np.cross(b - on_axis, axis), axis=1)
        print(
            f"{name}: {len(points)} cloud points, {len(a)} twin pairs; singular values "
            f"{np.round(singular, 2).tolist()}; axis {np.round(axis, 3).tolist()} through "
            f"{np.round(on_axis, 2).tolist()} mm"
        )
        print(
            f"  twins' radius difference median {np.median(abs(radius_a - radius_b)):.2f} mm, "
            f"height difference median {np.median(abs((a - b) @ axis)):.2f} mm"
        )
        for true_axis, _ in infos[obj_id].symmetries_continuous:
            true_axis = np.asarray(true_axis, dtype=float)
            cosine = abs(axis @ true_axis) / np.linalg.norm(true_axis)
            print(
                f"  models_info axis {true_axis.tolist()}: angle "
                f"{np.degrees(np.arccos(min(cosine, 1.0))):.1f} deg"
            )


if __name__ == "__main__":
    main()
