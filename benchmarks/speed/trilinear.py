"""Grid-field blend: `nerffeat_lite.fields.trilinear` vs ``grid_sample``, alone and in stage 1.

Usage: .venv/bin/python -m benchmarks.speed.trilinear [--threads 2] [--steps 40] [--rounds 3]
       [--json PATH]

1. The blend alone, forward + backward, at a stage-1 step's size (13 channels, 64^3 lattice,
   2048 rays x 48 samples), both ways, checked equal first.
2. Full-profile stage-1 steps on the gadget (`fit_stage1`, ``--steps`` steps from scratch, so the
   coarse 32^3 grid first, then 64^3), with the grid field reading through each of the two.

Rounds alternate so that the machine's drifting load hits both alike. Prints ms; asserts nothing.

JSON figures: ``blend_max_difference``, ``blend_ms`` (per way: the best round's forward +
backward), ``blend_rounds_ms``, ``stage1_step_ms`` (per way: the best round's ms per stage-1
step) and ``stage1_rounds_ms``.
"""

import argparse
import dataclasses
import time

import torch
import torch.nn.functional as F

from benchmarks.common import add_json_option, save_json
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.fields import grid as grid_module
from nerffeat_lite.fields.trilinear import trilinear
from nerffeat_lite.stage1.train import fit_stage1
from nerffeat_lite.views import load_views


def grid_sample_blend(lattice, points):
    """The reference: ``(R, R, R, K)`` lattice at ``(P, 3)`` points -> ``(P, K)``."""
    volume = lattice.permute(3, 0, 1, 2)[None]  # grid_sample's (1, K, z, y, x)
    values = F.grid_sample(volume, points.reshape(1, 1, 1, -1, 3), align_corners=True)
    return values.reshape(lattice.shape[3], -1).T


def blend_ms(blend, grid, points, repeats=5):
    start = time.perf_counter()
    for _ in range(repeats):
        grid.grad = None
        blend(grid, points).square().sum().backward()
    return (time.perf_counter() - start) / repeats * 1e3


def stage1_ms(blend, views, config):
    grid_module.trilinear = blend
    try:
        start = time.perf_counter()
        fit_stage1(views, config, seed=0, progress=False)
        return (time.perf_counter() - start) / config.steps * 1e3
    finally:
        grid_module.trilinear = trilinear


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3)
    add_json_option(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ways = {"grid_sample": grid_sample_blend, "trilinear": trilinear}

    generator = torch.Generator().manual_seed(0)
    grid = torch.randn(64, 64, 64, 13, generator=generator).requires_grad_()
    points = 1.6 * torch.rand(2048 * 48, 3, generator=generator) - 0.8
    difference = (trilinear(grid, points) - grid_sample_blend(grid, points)).abs().max().item()
    print(f"{args.threads} torch threads; blend: max |difference| {difference:.1e}")
    times = {name: [] for name in ways}
    for _ in range(args.rounds):
        for name, blend in ways.items():
            times[name].append(blend_ms(blend, grid, points))
    for name, values in times.items():
        print(f"blend forward + backward, {name:>11}: {min(values):6.1f} ms (best round)")
    blend_times = times

    config = preset("full")
    root = synthetic_dataset(config.data, progress=False)
    views = load_views(root, 1, config.stage1.crop_size)
    stage1 = dataclasses.replace(config.stage1, steps=args.steps)
    times = {name: [] for name in ways}
    for _ in range(args.rounds):
        for name, blend in ways.items():
            times[name].append(stage1_ms(blend, views, stage1))
    for name, values in times.items():
        rounds = ", ".join(f"{v:.0f}" for v in values)
        print(f"stage-1 step, {name:>11}: {min(values):6.1f} ms best ({rounds} ms per round)")
    figures = {
        "blend_max_difference": difference,
        "blend_ms": {name: min(values) for name, values in blend_times.items()},
        "blend_rounds_ms": blend_times,
        "stage1_step_ms": {name: min(values) for name, values in times.items()},
        "stage1_rounds_ms": times,
    }
    save_json("speed.trilinear", figures, args)


if __name__ == "__main__":
    main()
