"""Stage-1 targets: held-out PSNR / IoU / time per object, and the paper's field side by side.

Usage: .venv/bin/python -m benchmarks.targets.stage1 [--objects gadget brick ring] [--threads N]
       [--set NAME=VALUE ...] [--no-paper] [--json PATH]

For each object: fit the full-profile stage 1 on its 60 training views, then report the held-out
PSNR (whole crop and object pixels), mask IoU, depth error and mesh Chamfer distance on the clean
test views. Then, on the gadget, the paper's configuration (60 harmonics, 256-wide MLPs) is given
the same wall time, and both runs' held-out PSNR is tracked over time to report the ratio of times
to reach 25 dB. Prints figures; asserts nothing.

JSON figures: ``objects`` (per object: ``train_seconds``, ``psnr``, ``psnr_object``, ``iou``,
``depth_error_mm``, ``chamfer_mm``) and, unless ``--no-paper``, ``paper`` (``budget_seconds``,
``grid_psnr`` / ``grid_steps``, ``paper_psnr`` / ``paper_steps``, ``target_db``, the seconds each
took to reach it, None if not reached, and their ``ratio``, a lower bound when the MLP did not).
"""

import argparse
import dataclasses

import torch

from benchmarks.common import add_json_option, add_set_option, apply_overrides, save_json
from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.stage1.evaluate import chamfer_to_model, evaluate_stage1, object_mesh
from nerffeat_lite.stage1.train import Stage1Config, fit_stage1
from nerffeat_lite.views import load_views

TARGET_DB = 25.0


def held_out_tracker(held_out, n_samples, log):
    """A callback recording (training seconds, held-out PSNR) on three held-out views."""
    subset = held_out.subset([0, 1, 2])

    def track(step, model):
        log.append((model.history[-1]["seconds"], evaluate_stage1(model, subset, n_samples).psnr))

    return track


def time_to(log, target):
    return next((seconds for seconds, psnr in log if psnr >= target), None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["gadget", "brick", "ring"])
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument(
        "--no-paper", action="store_true", help="skip the paper-configuration comparison"
    )
    add_set_option(parser, Stage1Config)
    add_json_option(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    config = preset("full")
    config = dataclasses.replace(config, stage1=apply_overrides(config.stage1, args.set, parser))
    root = synthetic_dataset(config.data)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads; stage 1 = "
        f"{config.stage1.field} field, {config.stage1.steps} steps, "
        f"crops {config.stage1.crop_size} px"
    )
    print(
        f"{'object':8} {'train s':>8} {'PSNR':>6} {'obj PSNR':>9} {'IoU':>6} {'depth mm':>9} "
        f"{'chamfer mm':>11}"
    )
    logs = {}
    figures = {
        "field": config.stage1.field,
        "steps": config.stage1.steps,
        "crop_size": config.stage1.crop_size,
        "objects": {},
    }
    for name in args.objects:
        obj_id = make_object(name).obj_id
        views = load_views(root, obj_id, config.stage1.crop_size)
        held_out = load_views(
            root,
            obj_id,
            config.stage1.crop_size,
            split="test",
            anchor=views.anchor,
            with_depth=True,
            min_visib_fract=0.95,
        )
        log = []
        model = fit_stage1(
            views,
            config.stage1,
            seed=config.seed,
            progress=False,
            callback=held_out_tracker(held_out, config.stage1.n_samples, log),
            callback_every=25,
        )
        logs[name] = (model, log, views, held_out)
        m = evaluate_stage1(model, held_out, config.stage1.n_samples)
        chamfer = chamfer_to_model(object_mesh(model), root, obj_id)["mean"]
        print(
            f"{name:8} {model.history[-1]['seconds']:8.1f} {m.psnr:6.2f} {m.psnr_object:9.2f} "
            f"{m.iou:6.3f} {m.depth_error_mm:9.2f} {chamfer:11.2f}"
        )
        figures["objects"][name] = {
            "train_seconds": model.history[-1]["seconds"],
            "psnr": m.psnr,
            "psnr_object": m.psnr_object,
            "iou": m.iou,
            "depth_error_mm": m.depth_error_mm,
            "chamfer_mm": chamfer,
        }
    if "gadget" in logs and not args.no_paper:
        figures["paper"] = paper_comparison(config, logs)
    save_json("targets.stage1", figures, args)


def paper_comparison(config, logs) -> dict:
    """Give the paper's MLP field the gadget's grid training time; print and return both."""
    grid_model, grid_log, views, held_out = logs["gadget"]
    budget = grid_model.history[-1]["seconds"]
    paper = dataclasses.replace(
        config.stage1,
        field="mlp",
        mlp_harmonics=60,
        mlp_width=256,
        lr_head=1e-3,
        steps=1_000_000,
        max_seconds=budget,
    )
    paper_log = []
    paper_model = fit_stage1(
        views,
        paper,
        seed=config.seed,
        progress=False,
        callback=held_out_tracker(held_out, paper.n_samples, paper_log),
        callback_every=25,
    )
    m_grid = evaluate_stage1(grid_model, held_out, config.stage1.n_samples)
    m_paper = evaluate_stage1(paper_model, held_out, paper.n_samples)
    print(f"\nsame wall time ({budget:.1f} s of training), gadget, held-out PSNR:")
    print(f"  grid field:  {m_grid.psnr:6.2f} dB after {grid_model.history[-1]['step']} steps")
    print(f"  paper MLP:   {m_paper.psnr:6.2f} dB after {paper_model.history[-1]['step']} steps")
    t_grid, t_paper = time_to(grid_log, TARGET_DB), time_to(paper_log, TARGET_DB)
    ratio, ratio_is_lower_bound = None, False
    if t_grid is None:
        print(f"  grid field did not reach {TARGET_DB} dB")
    elif t_paper is None:
        ratio, ratio_is_lower_bound = budget / t_grid, True
        print(
            f"  time to {TARGET_DB} dB: grid {t_grid:.1f} s; paper MLP not within {budget:.1f} s "
            f"(ratio > {ratio:.1f})"
        )
    else:
        ratio = t_paper / t_grid
        print(
            f"  time to {TARGET_DB} dB: grid {t_grid:.1f} s, paper MLP {t_paper:.1f} s "
            f"(ratio {ratio:.1f})"
        )
    return {
        "budget_seconds": budget,
        "grid_psnr": m_grid.psnr,
        "grid_steps": grid_model.history[-1]["step"],
        "paper_psnr": m_paper.psnr,
        "paper_steps": paper_model.history[-1]["step"],
        "target_db": TARGET_DB,
        "grid_seconds_to_target": t_grid,
        "paper_seconds_to_target": t_paper,
        "ratio": ratio,
        "ratio_is_lower_bound": ratio_is_lower_bound,
    }


if __name__ == "__main__":
    main()
