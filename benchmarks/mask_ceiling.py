"""The best held-out mask IoU a stage-1 model can reach on the series' crops (the data's ceiling).

Usage: .venv/bin/python benchmarks/mask_ceiling.py [--objects gadget brick ring] [--crop-size 64]

For every clean test view (visible fraction >= 0.95) of each object, the crop the evaluation uses
(`square_crop_around_mask` of the dataset's visible mask) is cut from the mask in two ways, nearest
neighbour and `nerffeat_lite.crops.crop_mask` (bilinear, cut at 0.5), and compared with the
object's true silhouette at the crop camera: the mesh rendered by `data_synth` with the crop's
intrinsics, which is what a perfect field would render. Prints the mean and lowest IoU per object;
asserts nothing. Reads the CAD model (an evaluation-only script).
"""

import argparse

import numpy as np

from data_synth import make_object
from data_synth.renderer import render
from nerffeat_lite.bop.images import load_mask
from nerffeat_lite.bop.reader import BopDataset
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.crops import crop_image, crop_mask, square_crop_around_mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["gadget", "brick", "ring"])
    parser.add_argument("--crop-size", type=int, default=preset("full").stage1.crop_size)
    args = parser.parse_args()
    root = synthetic_dataset(preset("full").data)
    size = args.crop_size
    print(f"IoU of the true silhouette with the {size} px crops' masks, clean test views")
    print(f"{'object':8} {'views':>5} {'nearest':>14} {'crop_mask':>14}")
    for name in args.objects:
        obj = make_object(name)
        frames = [
            f
            for f in BopDataset(root, "test").frames(obj_id=obj.obj_id)
            if f.visib_fract is None or f.visib_fract >= 0.95
        ]
        scores = {"nearest": [], "crop_mask": []}
        for frame in frames:
            mask = load_mask(frame.mask_visib_path)
            crop = square_crop_around_mask(mask, size=size)
            truth = render(obj, crop.intrinsics(frame.K), frame.T_m2c, size, size).mask.astype(bool)
            scores["nearest"].append(iou(crop_image(mask, crop, nearest=True), truth))
            scores["crop_mask"].append(iou(crop_mask(mask, crop), truth))
        cells = [f"{np.mean(v):.3f} (min {np.min(v):.3f})" for v in scores.values()]
        print(f"{name:8} {len(frames):5d} {cells[0]:>14} {cells[1]:>14}")


if __name__ == "__main__":
    main()
