"""What symmetry does the learned feature cloud show, without symmetry labels?

Usage: .venv/bin/python benchmarks/cloud_symmetry.py [--objects gadget brick ring]

Loads (or trains) each object's full-profile stage 1 and 2, builds notebook 04's feature cloud
(object frame, mm) and runs `nerffeat_lite.inference.cloud_symmetry.find_cloud_symmetry` with the
profile's settings. Prints the twins' singular values (a small last one: the chords share one
perpendicular axis), the axis and its angle to the symmetry axes of models_info (read for this
comparison only: the continuous axis, or the axis of each discrete half turn), the chance level
(the fraction of random far pairs whose features agree), the chance-corrected score of each scored
rotation about the axis (from the fraction of points that land on a point with an agreeing
feature), the turns found, and the search's time. Asserts nothing.
"""

import argparse
import time

import numpy as np
from trained import model_and_cloud

from nerffeat_lite.bop import load_models_info
from nerffeat_lite.config import preset
from nerffeat_lite.inference.cloud_symmetry import find_cloud_symmetry
from nerffeat_lite.inference.estimator import object_points


def reference_axes(info) -> list[np.ndarray]:
    """Unit axes of models_info's continuous symmetries and of its discrete rotations."""
    axes = [np.asarray(axis, float) for axis, _ in info.symmetries_continuous]
    for transform in info.symmetries_discrete:
        rotation = np.asarray(transform, float).reshape(4, 4)[:3, :3]
        values, vectors = np.linalg.eig(rotation)
        axes.append(np.real(vectors[:, np.argmin(abs(values - 1.0))]))
    return [axis / np.linalg.norm(axis) for axis in axes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["gadget", "brick", "ring"])
    args = parser.parse_args()
    config = preset("full")
    search = config.inference.symmetry
    for name in args.objects:
        root, obj_id, model, cloud = model_and_cloud(config, name)
        points, features = object_points(model.stage1, cloud.points), cloud.features.numpy()
        start = time.perf_counter()
        found = find_cloud_symmetry(points, features, search)
        seconds = time.perf_counter() - start
        kind = "continuous" if found.continuous else ("discrete" if found.found else "none")
        print(
            f"{name}: {len(points)} cloud points, search {seconds:.2f} s; singular values "
            f"{np.round(found.chord_singular_values, 2).tolist()}; "
            f"axis {np.round(found.axis, 3).tolist()} through "
            f"{np.round(found.centre, 1).tolist()} mm; symmetry {kind}, "
            f"{len(found.turns_deg)} turns {found.turns_deg[:6].round(0).tolist()}"
        )
        for axis in reference_axes(load_models_info(root)[obj_id]):
            angle = np.degrees(np.arccos(min(1.0, abs(found.axis @ axis))))
            print(f"  models_info axis {np.round(axis, 3).tolist()}: {angle:.1f} deg")
        scores = zip(found.angles_deg, found.scores, strict=True)
        print(
            f"  chance level {found.chance:.3f}; corrected scores: "
            + " ".join(f"{a:.0f}:{s:.2f}" for a, s in scores)
        )
        away = np.minimum(found.angles_deg, 360 - found.angles_deg) >= 30
        print(f"  highest score 30 deg or more from the identity: {found.scores[away].max():.2f}")


if __name__ == "__main__":
    main()
