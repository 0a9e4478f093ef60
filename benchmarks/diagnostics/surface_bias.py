"""Where the surface points sit: signed distance to the true mesh by the depth that defines them.

Usage: .venv/bin/python -m benchmarks.diagnostics.surface_bias [--objects gadget brick ring]
       [--samples 256] [--quantiles 0.1 0.2 0.3 0.5] [--json PATH]

Loads (or fits) each object's full-profile stage 1 and renders its 60 training views' masked rays
(``--samples`` per ray). For the expected depth and each weight quantile
(`nerffeat_lite.rendering.volume.quantile_depth`) it places a point on every ray of an opaque
pixel, thins the points as the feature cloud is thinned (`nerffeat_lite.stage2.surface.thin_points`,
the inference's cloud spacing), maps them to the object frame and prints the signed distance to
the true mesh along its normal (+ outside): mean, median, and the median of its absolute value.
This is the measurement behind `nerffeat_lite.stage2.surface.SURFACE_QUANTILE`. Reads the CAD
model (an evaluation-only script). Prints figures; asserts nothing.

JSON figures: ``rows``, one per (object, depth): ``object``, ``depth`` (``"expected"`` or the
weight quantile), ``mean_mm``, ``median_mm``, ``median_abs_mm`` and ``points``.
"""

import argparse

import numpy as np
import torch

from benchmarks.common import add_json_option, save_json
from benchmarks.diagnostics.add_gap import signed_surface_distance
from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.geometry.cameras import camera_rays, pixel_grid
from nerffeat_lite.inference.cloud_frame import object_points
from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import quantile_depth, render_rays
from nerffeat_lite.stage1.artifacts import stage1_model
from nerffeat_lite.stage1.train import UNIT_BOX
from nerffeat_lite.stage2.surface import thin_points
from nerffeat_lite.views import load_views


@torch.no_grad()
def surface_points(stage1, views, n_samples, quantiles):
    """``{"expected" | q: (M, 3)}`` points (normalised frame) on the opaque masked rays."""
    poses = torch.as_tensor(stage1.bounds.normalise_pose(views.world_to_camera.numpy())).float()
    size = views.images.shape[1]
    pixels = pixel_grid(size, size, dtype=torch.float32)
    points = {key: [] for key in ("expected", *quantiles)}
    for K, pose, mask in zip(views.K.float(), poses, views.masks, strict=True):
        origins, directions = (x[0] for x in camera_rays(K[None], pose[None], pixels[None]))
        near, far, hit = ray_box_intersection(origins, directions, *UNIT_BOX)
        index = torch.nonzero(hit & mask.reshape(-1)).squeeze(-1)
        samples = stratified_samples(near[index], far[index], n_samples, jitter=False)
        out = render_rays(stage1.renderable, origins[index], directions[index], samples)
        opaque = out.silhouette > 0.5
        depths = {"expected": out.depth}
        for q in quantiles:
            depths[q] = quantile_depth(out.weights, out.samples, out.silhouette, q)
        for key, depth in depths.items():
            ray_points = origins[index] + depth[:, None] * directions[index]
            points[key].append(ray_points[opaque])
    return {key: torch.cat(value) for key, value in points.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["gadget", "brick", "ring"])
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--quantiles", nargs="+", type=float, default=[0.1, 0.2, 0.3, 0.5])
    add_json_option(parser)
    args = parser.parse_args()
    config = preset("full")
    root = synthetic_dataset(config.data)
    print("signed distance to the true surface (mm, + outside): mean / median / median |d|")
    rows = []
    for name in args.objects:
        obj = make_object(name)
        stage1, _ = stage1_model(root, obj.obj_id, config.stage1, seed=config.seed, progress=False)
        views = load_views(root, obj.obj_id, config.stage2.crop_size, segment=False)
        for key, points in surface_points(stage1, views, args.samples, args.quantiles).items():
            thinned = thin_points(points, config.inference.cloud_spacing)
            distance = signed_surface_distance(obj.mesh, object_points(stage1, thinned))
            label = "expected depth" if key == "expected" else f"quantile {key:.2f}"
            print(
                f"  {name:7s} {label:15s} {distance.mean():+6.2f} / {np.median(distance):+6.2f}"
                f" / {np.median(np.abs(distance)):5.2f}   ({len(distance)} points)",
                flush=True,
            )
            rows.append(
                {
                    "object": name,
                    "depth": key,
                    "mean_mm": distance.mean(),
                    "median_mm": np.median(distance),
                    "median_abs_mm": np.median(np.abs(distance)),
                    "points": len(distance),
                }
            )
    save_json("diagnostics.surface_bias", {"samples": args.samples, "rows": rows}, args)


if __name__ == "__main__":
    main()
