"""What symmetry does the learned feature cloud show, without symmetry labels?

Usage: .venv/bin/python -m benchmarks.diagnostics.cloud_symmetry [--objects gadget brick ring]
       [--json PATH]

Loads (or trains) each object's full-profile stage 1 and 2, builds notebook 04's feature cloud
(object frame, mm) and runs `nerffeat_lite.inference.cloud_symmetry.find_cloud_symmetry` with the
profile's settings. Prints the twins' singular values (a small last one: the chords share one
perpendicular axis), the axis and its angle to the symmetry axes of models_info (read for this
comparison only: the continuous axis, or the axis of each discrete half turn), the chance level
(the fraction of random far pairs whose features agree), the chance-corrected score of each scored
rotation about the axis (from the fraction of points that land on a point with an agreeing
feature), the turns found, and the search's time. Asserts nothing.

JSON figures: ``objects``, per object: ``cloud_points``, ``search_seconds``,
``singular_values``, ``axis``, ``centre_mm``, ``symmetry`` (``continuous``, ``discrete`` or
``none``), ``turns_deg`` (all of them), ``reference_axes`` (each models_info ``axis`` and its
``angle_deg`` to the found one), ``chance``, ``angles_deg`` and ``scores`` (the corrected score
of each scored rotation) and ``highest_score_away`` (30 deg or more from the identity).
"""

import argparse
import time

import numpy as np

from benchmarks.common import add_json_option, save_json, trained_run
from nerffeat_lite.bop import load_models_info
from nerffeat_lite.config import preset
from nerffeat_lite.inference.cloud_frame import object_points
from nerffeat_lite.inference.cloud_symmetry import find_cloud_symmetry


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
    add_json_option(parser)
    args = parser.parse_args()
    config = preset("full")
    search = config.inference.symmetry.search
    objects = {}
    for name in args.objects:
        root, obj_id, run = trained_run(config, name)
        points, features = (
            object_points(run.model.stage1, run.cloud.points),
            run.cloud.features.numpy(),
        )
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
        references = []
        for axis in reference_axes(load_models_info(root)[obj_id]):
            angle = np.degrees(np.arccos(min(1.0, abs(found.axis @ axis))))
            print(f"  models_info axis {np.round(axis, 3).tolist()}: {angle:.1f} deg")
            references.append({"axis": axis, "angle_deg": angle})
        scores = zip(found.angles_deg, found.scores, strict=True)
        print(
            f"  chance level {found.chance:.3f}; corrected scores: "
            + " ".join(f"{a:.0f}:{s:.2f}" for a, s in scores)
        )
        away = np.minimum(found.angles_deg, 360 - found.angles_deg) >= 30
        print(f"  highest score 30 deg or more from the identity: {found.scores[away].max():.2f}")
        objects[name] = {
            "cloud_points": len(points),
            "search_seconds": seconds,
            "singular_values": found.chord_singular_values,
            "axis": found.axis,
            "centre_mm": found.centre,
            "symmetry": kind,
            "turns_deg": found.turns_deg,
            "reference_axes": references,
            "chance": found.chance,
            "angles_deg": found.angles_deg,
            "scores": found.scores,
            "highest_score_away": found.scores[away].max(),
        }
    save_json("diagnostics.cloud_symmetry", {"objects": objects}, args)


if __name__ == "__main__":
    main()
