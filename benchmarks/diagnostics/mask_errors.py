"""Where the mask head is wrong: its wrong pixels by their distance to the true mask's outline.

Usage: .venv/bin/python -m benchmarks.diagnostics.mask_errors [--object gadget] [--seed S]
       [--set NAME=VALUE ...] [--json PATH]
       (--set takes a Stage2Config field of the model to load, e.g. --set unet.stem_stride=2)

Loads (or trains) the object's full-profile stage-2 model and runs its mask head on the 64 px crops
of the clean test views (their own backgrounds) and of the training views (unaugmented, with their
backgrounds: what the head was trained on, before the augmentation pasted others). For each set it
prints the mean IoU against the crops' masks, how the wrong pixels split by their distance to the
mask's outline (the Euclidean distance transform of the mask and of its complement, pixels), and
two what-ifs: the IoU with every wrong pixel within 2 px of the outline set right (an outline that
is exactly placed), and with every farther one set right (no blobs or holes). A head whose errors
sit along the outline gains from resolution and sharper edges, one whose errors lie far from it
from context. The lowest IoUs show whether a few views dominate. Prints figures; asserts nothing.

JSON figures: ``object``, ``unet`` (``widths``, ``stem_stride``, ``steps``, ``dtype``), ``seed``
and ``sets`` (``clean test views`` and ``training views``: ``crops``, ``iou``,
``wrong_pixels_per_crop``, ``mask_pixels_per_crop``, ``wrong_share_by_distance`` (per band, as
``"low-high"`` px), ``iou_near_fixed``, ``iou_far_fixed`` and ``lowest_ious``).
"""

import argparse

import cv2
import numpy as np

from benchmarks.common import add_json_option, add_model_options, model_config, save_json
from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.evaluation.pose_scoring import CLEAN_VISIBILITY
from nerffeat_lite.stage2.artifacts import stage2_model
from nerffeat_lite.stage2.evaluate import cnn_outputs
from nerffeat_lite.views import load_views

BANDS_PX = ((0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, np.inf))
"""Distance bands of the wrong pixels to the outline, pixels (lower bound excluded but for 0)."""
NEAR_PX = 2.0


def distance_to_outline(mask: np.ndarray) -> np.ndarray:
    """``(H, W)`` float: each pixel's distance (px) to the nearest pixel of the other side of the
    ``(H, W)`` bool ``mask``'s outline (1 for the pixels next to it)."""
    inside = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    outside = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.where(mask, inside, outside)


def iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    return float((predicted & truth).sum() / max((predicted | truth).sum(), 1))


def report(name: str, predicted: np.ndarray, truth: np.ndarray) -> dict:
    """Print and return one set's figures; ``predicted`` and ``truth`` are ``(N, H, W)`` bool."""
    counts = np.zeros(len(BANDS_PX))
    ious, near_fixed, far_fixed = [], [], []
    for p, m in zip(predicted, truth, strict=True):
        distance, wrong = distance_to_outline(m), p != m
        for k, (low, high) in enumerate(BANDS_PX):
            band = (distance > low) & (distance <= high) if low else distance <= high
            counts[k] += (wrong & band).sum()
        near = wrong & (distance <= NEAR_PX)
        ious.append(iou(p, m))
        near_fixed.append(iou(np.where(near, m, p), m))
        far_fixed.append(iou(np.where(wrong & ~near, m, p), m))
    shares = ", ".join(
        f"{low:g}-{high:g} px {c / max(counts.sum(), 1):.2f}"
        for (low, high), c in zip(BANDS_PX, counts, strict=True)
    )
    print(f"{name}: {len(truth)} crops, IoU {np.mean(ious):.3f}")
    per_crop, mask_size = counts.sum() / len(truth), truth.sum() / len(truth)
    print(f"  wrong pixels per crop {per_crop:.0f} (mask pixels {mask_size:.0f})")
    print(f"  by distance to the outline: {shares}")
    print(
        f"  IoU with the wrong pixels within {NEAR_PX:g} px set right {np.mean(near_fixed):.3f}, "
        f"with the farther ones set right {np.mean(far_fixed):.3f}"
    )
    print(f"  lowest IoUs: {', '.join(f'{v:.3f}' for v in sorted(ious)[:5])}")
    return {
        "crops": len(truth),
        "iou": np.mean(ious),
        "wrong_pixels_per_crop": per_crop,
        "mask_pixels_per_crop": mask_size,
        "wrong_share_by_distance": {
            f"{low:g}-{high:g}": c / max(counts.sum(), 1)
            for (low, high), c in zip(BANDS_PX, counts, strict=True)
        },
        "iou_near_fixed": np.mean(near_fixed),
        "iou_far_fixed": np.mean(far_fixed),
        "lowest_ious": sorted(ious)[:5],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    add_model_options(parser)
    add_json_option(parser)
    args = parser.parse_args()
    config = model_config(args, parser)
    stage2 = config.stage2
    root = synthetic_dataset(config.data)
    obj_id = make_object(args.object).obj_id
    model, _ = stage2_model(root, obj_id, config.stage1, stage2, seed=config.seed)
    print(
        f"{args.object}: U-Net {stage2.unet.widths}, stem stride {stage2.unet.stem_stride}, "
        f"{stage2.steps} steps, {stage2.unet.dtype}, seed {config.seed}"
    )
    sets = (("clean test views", "test", CLEAN_VISIBILITY), ("training views", "train", 0.0))
    figures = {
        "object": args.object,
        "unet": {
            "widths": stage2.unet.widths,
            "stem_stride": stage2.unet.stem_stride,
            "steps": stage2.steps,
            "dtype": stage2.unet.dtype,
        },
        "seed": config.seed,
        "sets": {},
    }
    for name, split, min_visib_fract in sets:
        views = load_views(
            root,
            obj_id,
            stage2.crop_size,
            segment=False,
            split=split,
            min_visib_fract=min_visib_fract,
        )
        _, logits = cnn_outputs(model, views.images)
        figures["sets"][name] = report(name, (logits > 0).numpy(), views.masks.numpy())
    save_json("diagnostics.mask_errors", figures, args)


if __name__ == "__main__":
    main()
