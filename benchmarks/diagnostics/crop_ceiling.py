"""What a perfect stage-1 field scores on the series' held-out crops: the data's IoU and PSNR.

Usage: .venv/bin/python -m benchmarks.diagnostics.crop_ceiling [--objects gadget brick ring]
       [--crop-size 64] [--json PATH]

For every clean test view (visible fraction >= 0.95) of each object, the crop the evaluation uses
(`square_crop_around_mask` of the dataset's visible mask) is cut as `nerffeat_lite.views.load_views`
cuts it, and compared with the object rendered by `data_synth` at the crop camera (the crop's
intrinsics, one ray per crop pixel centre): what a field with the true geometry and colours
renders, since a field is rendered the same way.

- IoU: the true silhouette against the crop's mask cut two ways, nearest neighbour and
  `nerffeat_lite.geometry.crops.crop_mask` (bilinear, cut at 0.5; the evaluation's).
- PSNR: the true rendering against the segmented colour crop (`stage1_eval`'s target). The crop
  is resampled bilinearly from the aliased source image (one ray per source pixel), so its edges
  are blends that no single ray per crop pixel reproduces: a fitted field, which averages many
  views' edges, can score above this figure, but it shows how much of the PSNR the edges cap.
  The source image itself is reproduced exactly (``source max diff``: the same render at the
  source camera, cut the same way, against the crop, in 1/255 steps), so the gap is the
  resampling.

Prints means and minima per object; asserts nothing. Reads the CAD model (an evaluation-only
script).

JSON figures: ``crop_size`` and ``objects``, per object: ``views`` and, each as ``mean`` and
``min``, ``iou_nearest``, ``iou_crop_mask``, ``psnr_db`` and ``source_max_diff``.
"""

import argparse

import numpy as np

from benchmarks.common import add_json_option, save_json
from data_synth import make_object
from data_synth.renderer import render
from nerffeat_lite.bop.images import load_mask, load_rgb
from nerffeat_lite.bop.reader import BopDataset
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.geometry.crops import crop_image, crop_mask, square_crop_around_mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    return float(-10.0 * np.log10(max(np.mean((a - b) ** 2), 1e-12)))


def segmented_crop(rgb: np.ndarray, mask: np.ndarray, crop, mask_crop: np.ndarray) -> np.ndarray:
    """The stage-1 target as `load_views` makes it: segment, resample, segment; float in [0, 1]."""
    image = crop_image(rgb * mask[..., None], crop) * mask_crop[..., None]
    return image.astype(np.float32) / 255.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["gadget", "brick", "ring"])
    parser.add_argument("--crop-size", type=int, default=preset("full").stage1.crop_size)
    add_json_option(parser)
    args = parser.parse_args()
    root = synthetic_dataset(preset("full").data)
    size = args.crop_size
    print(f"The true object rendered at the {size} px crop cameras vs the crops, clean test views")
    header = ("IoU nearest", "IoU crop_mask", "PSNR dB", "source max diff")
    print(f"{'object':8} {'views':>5} " + " ".join(f"{h:>18}" for h in header))
    keys = dict(
        zip(header, ("iou_nearest", "iou_crop_mask", "psnr_db", "source_max_diff"), strict=True)
    )
    objects = {}
    for name in args.objects:
        obj = make_object(name)
        frames = [
            f
            for f in BopDataset(root, "test").frames(obj_id=obj.obj_id)
            if f.visib_fract is None or f.visib_fract >= 0.95
        ]
        scores = {h: [] for h in header}
        for frame in frames:
            mask, rgb = load_mask(frame.mask_visib_path), load_rgb(frame.rgb_path)
            crop = square_crop_around_mask(mask, size=size)
            mask_crop = crop_mask(mask, crop)
            target = segmented_crop(rgb, mask, crop, mask_crop)
            truth = render(obj, crop.intrinsics(frame.K), frame.T_m2c, size, size)
            scores["IoU nearest"].append(
                iou(crop_image(mask, crop, nearest=True), truth.mask.astype(bool))
            )
            scores["IoU crop_mask"].append(iou(mask_crop, truth.mask.astype(bool)))
            scores["PSNR dB"].append(psnr(np.round(truth.rgb * 255.0) / 255.0, target))
            source = render(obj, frame.K, frame.T_m2c, rgb.shape[1], rgb.shape[0])
            source_rgb = np.round(source.rgb * 255.0).astype(np.uint8)
            resampled = segmented_crop(source_rgb, mask, crop, mask_crop)
            scores["source max diff"].append(float(np.abs(resampled - target).max() * 255.0))
        cells = [f"{np.mean(v):.3f} (min {np.min(v):.3f})" for v in scores.values()]
        print(f"{name:8} {len(frames):5d} " + " ".join(f"{c:>18}" for c in cells))
        objects[name] = {"views": len(frames)} | {
            keys[h]: {"mean": np.mean(v), "min": np.min(v)} for h, v in scores.items()
        }
    save_json("diagnostics.crop_ceiling", {"crop_size": size, "objects": objects}, args)


if __name__ == "__main__":
    main()
