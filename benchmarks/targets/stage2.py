"""Stage-2 targets: held-out correspondence accuracy, mask-head IoU and training time.

Usage: .venv/bin/python -m benchmarks.targets.stage2 [--object gadget] [--steps N] [--threads N]
       [--seed S] [--cnn-from OBJECT] [--set NAME=VALUE ...] [--json PATH]
       (--set takes a Stage2Config field, e.g. --set "unet.widths=(16, 32, 64, 128)")

Fits (or loads from the cache) the full-profile stage 1 of the object, then trains stage 2 on its
60 training views and reports, on the clean test views with their random backgrounds: the
fraction of masked pixels whose best-matching cloud point lies within 0.1 diameter of the true
surface point, the median match error, and the IoU of the mask head's mask (its largest
component, as inference takes it; the raw positive logits beside it); for a symmetric object also
the fraction within 0.1 diameter of the nearest symmetric image of the true point (the
symmetries come from models_info, for this evaluation only). The held-out figures are
also tracked during training (their time is excluded from the clock), and an untrained U-Net and
feature field give the chance level. ``--seed`` replaces the profile's seed (0) for both stages, to
see how much of a difference between settings is one run's luck. ``--cnn-from`` starts the U-Net
from another object's full-profile U-Net (loaded from the cache or trained first;
`nerffeat_lite.stage2.train.fit_stage2`'s ``initial_cnn``). The trained model is cached where the
notebooks look for it, except with ``--cnn-from`` (it is not the pipeline's model). Prints
figures; asserts nothing.

JSON figures: ``object``, ``stage1_cached``, ``stage1_seconds``, ``chance`` (the untrained
networks' ``correspondence_accuracy`` and ``mask_iou``), ``tracking`` (one entry per tracked step:
``step``, ``seconds``, ``infonce``, ``correspondence_accuracy``, ``symmetric_accuracy``,
``mask_iou``, ``median_error_mm``), then the final ``correspondence_accuracy``, ``mask_iou``,
``seconds`` (surface points + training), ``targets`` (each one's ``target``, ``relation`` and
``met``), ``mask_iou_raw``, ``median_error_mm``, ``diameter_mm``, ``symmetric_accuracy`` (None
for an asymmetric object), ``symmetry_transforms``, ``training_views``, ``held_out_views``,
``crop_size``, ``steps`` and ``cnn_from``.
"""

import argparse
import dataclasses
import time

import torch

from benchmarks.common import add_json_option, add_set_option, apply_overrides, save_json
from data_synth import make_object
from nerffeat_lite.bop import load_models_info
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.evaluation.metrics import symmetry_transforms
from nerffeat_lite.stage1.artifacts import stage1_cache_path, stage1_model
from nerffeat_lite.stage2.artifacts import save_stage2, stage2_cache_path, stage2_model
from nerffeat_lite.stage2.config import Stage2Config
from nerffeat_lite.stage2.evaluate import evaluate_stage2, feature_cloud
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.stage2.train import fit_stage2, untrained_stage2
from nerffeat_lite.views import load_views

TARGETS = {"correspondence_accuracy": 0.80, "mask_iou": 0.95, "seconds": 180.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--steps", type=int, default=None, help="override the profile's steps")
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads (default: torch's); the training steps always run in one, and with "
        "more than one a worker process makes the batches ahead",
    )
    parser.add_argument("--seed", type=int, default=None, help="the profile's seed if omitted")
    parser.add_argument(
        "--cnn-from", default=None, help="start the U-Net from this object's full-profile U-Net"
    )
    add_set_option(parser, Stage2Config)
    add_json_option(parser)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    config = preset("full")
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    stage2 = config.stage2
    if args.steps:
        stage2 = dataclasses.replace(stage2, steps=args.steps)
    stage2 = apply_overrides(stage2, args.set, parser)
    root = synthetic_dataset(config.data)
    obj_id = make_object(args.object).obj_id
    info = load_models_info(root)[obj_id]
    diameter = info.diameter
    symmetries = symmetry_transforms(info, max_step_rad=0.05)
    symmetric = len(symmetries) > 1
    stage1, cached = stage1_model(root, obj_id, config.stage1, seed=config.seed, progress=False)
    print(f"stage 1 ({'cached' if cached else 'fitted'}): {stage1.history[-1]['seconds']:.1f} s")
    views = load_views(root, obj_id, stage2.crop_size, segment=False)
    held_out = load_views(
        root,
        obj_id,
        stage2.crop_size,
        split="test",
        anchor=views.anchor,
        with_depth=True,
        min_visib_fract=0.95,
        segment=False,
    )
    start = time.perf_counter()
    surfaces = surface_maps(stage1, views, stage2.surface_samples)
    surface_seconds = time.perf_counter() - start

    def held_out_metrics(model):
        cloud = feature_cloud(model, surfaces, config.inference.cloud_spacing)
        return evaluate_stage2(
            model, held_out, cloud, diameter, symmetries=symmetries if symmetric else None
        )

    tracking = []

    def track(step, model):
        metrics = held_out_metrics(model)
        tracking.append(
            {
                "step": step,
                "seconds": model.history[-1]["seconds"],
                "infonce": model.history[-1]["contrastive"],
                "correspondence_accuracy": metrics.correspondence_accuracy,
                "symmetric_accuracy": metrics.symmetric_accuracy if symmetric else None,
                "mask_iou": metrics.mask_iou,
                "median_error_mm": metrics.median_error_mm,
            }
        )
        print(
            f"  step {step:5d}  {model.history[-1]['seconds']:6.1f} s  InfoNCE "
            f"{model.history[-1]['contrastive']:.3f}  "
            f"accuracy {metrics.correspondence_accuracy:.3f}"
            + (f" (up to symmetry {metrics.symmetric_accuracy:.3f})" if symmetric else "")
            + f"  IoU {metrics.mask_iou:.3f}  median error {metrics.median_error_mm:.1f} mm",
            flush=True,
        )

    initial_cnn = None
    if args.cnn_from is not None:
        if args.cnn_from == args.object:
            parser.error("--cnn-from must name another object than --object")
        source_id = make_object(args.cnn_from).obj_id
        source, _ = stage2_model(root, source_id, config.stage1, config.stage2, config.seed, False)
        initial_cnn = source.cnn
        print(f"U-Net started from the {args.cnn_from}'s ({source.history[-1]['step']} steps)")
    chance = held_out_metrics(untrained_stage2(stage1, stage2, seed=config.seed))
    print(
        f"untrained networks: accuracy {chance.correspondence_accuracy:.3f}, "
        f"IoU {chance.mask_iou:.3f}"
    )
    model = fit_stage2(
        stage1,
        views,
        stage2,
        seed=config.seed,
        progress=False,
        surfaces=surfaces,
        callback=track,
        callback_every=max(1, stage2.steps // 4),
        initial_cnn=initial_cnn,
    )
    if initial_cnn is None:
        # The model is the one `stage2_model` would train (same views, seed, settings): cache
        # it, so that benchmarks.targets.inference and the notebooks load it instead of training.
        save_stage2(
            model,
            stage2_cache_path(root, obj_id, config.stage1, stage2, config.seed),
            stage1_cache_path(root, obj_id, config.stage1, config.seed),
        )
    metrics = held_out_metrics(model)
    seconds = model.history[-1]["seconds"] + surface_seconds
    print(
        f"\n{args.object}: {len(views)} training views, {len(held_out)} clean held-out views, "
        f"{stage2.crop_size} px, {model.history[-1]['step']} steps, "
        f"{torch.get_num_threads()} threads"
    )
    rows = [
        (
            "correspondence accuracy",
            metrics.correspondence_accuracy,
            ">=",
            "correspondence_accuracy",
        ),
        ("mask-head IoU (largest component)", metrics.mask_iou, ">=", "mask_iou"),
        ("stage-2 seconds (surface points + training)", seconds, "<=", "seconds"),
    ]
    targets = {}
    for name, value, relation, key in rows:
        target = TARGETS[key]
        met = value >= target if relation == ">=" else value <= target
        verdict = "met" if met else "NOT met"
        print(f"  {name:44s} {value:8.3f}   target {relation} {target:g}: {verdict}")
        targets[key] = {"target": target, "relation": relation, "met": met}
    print(f"  mask-head IoU of every positive logit: {metrics.mask_iou_raw:.3f}")
    print(f"  median match error: {metrics.median_error_mm:.1f} mm (diameter {diameter:.1f} mm)")
    if symmetric:
        print(
            f"  accuracy up to the {len(symmetries)} symmetry transforms: "
            f"{metrics.symmetric_accuracy:.3f}"
        )
    figures = {
        "object": args.object,
        "stage1_cached": cached,
        "stage1_seconds": stage1.history[-1]["seconds"],
        "chance": {
            "correspondence_accuracy": chance.correspondence_accuracy,
            "mask_iou": chance.mask_iou,
        },
        "tracking": tracking,
        "correspondence_accuracy": metrics.correspondence_accuracy,
        "mask_iou": metrics.mask_iou,
        "seconds": seconds,
        "targets": targets,
        "mask_iou_raw": metrics.mask_iou_raw,
        "median_error_mm": metrics.median_error_mm,
        "diameter_mm": diameter,
        "symmetric_accuracy": metrics.symmetric_accuracy if symmetric else None,
        "symmetry_transforms": len(symmetries),
        "training_views": len(views),
        "held_out_views": len(held_out),
        "crop_size": stage2.crop_size,
        "steps": model.history[-1]["step"],
        "cnn_from": args.cnn_from,
    }
    save_json("targets.stage2", figures, args)


if __name__ == "__main__":
    main()
