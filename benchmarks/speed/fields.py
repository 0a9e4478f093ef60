"""Training-step time of the learned fields on this machine.

Usage: .venv/bin/python -m benchmarks.speed.fields [--threads N] [--json PATH]

One step = render 4096 rays x 64 samples through the [-1, 1]^3 cube, MSE on colour and silhouette,
backward, Adam step. Prints the best of a few steps (after one warm-up step) per field
configuration; asserts nothing. On a 2-core machine shared with another busy process, two torch
threads can be many times slower than one: compare ``--threads 1``.

JSON figures: ``rays``, ``samples`` and ``fields``, one per configuration: ``name``,
``ms_per_step`` (the best step) and ``m_samples_per_s``.
"""

import argparse
import time

import torch

from benchmarks.common import add_json_option, save_json
from nerffeat_lite.fields import GridField, NerfMLPField
from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import render_rays

RAYS, SAMPLES = 4096, 64


def cube_rays(generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit rays from a sphere of radius 3 aimed at points near the centre of the cube."""
    origins = torch.randn(RAYS, 3, generator=generator)
    origins = 3.0 * origins / origins.norm(dim=-1, keepdim=True)
    directions = 0.6 * (torch.rand(RAYS, 3, generator=generator) - 0.5) - origins
    return origins, directions / directions.norm(dim=-1, keepdim=True)


def step_time(field: torch.nn.Module, optimiser: torch.optim.Optimizer, repeats: int) -> float:
    """Best wall time in seconds of one training step, after a warm-up step."""
    generator = torch.Generator().manual_seed(0)
    origins, directions = cube_rays(generator)
    near, far, _ = ray_box_intersection(origins, directions, -torch.ones(3), torch.ones(3))
    target_colour = torch.rand(RAYS, 3, generator=generator)
    target_silhouette = (torch.rand(RAYS, generator=generator) > 0.5).float()
    best = float("inf")
    for attempt in range(repeats + 1):
        start = time.perf_counter()
        samples = stratified_samples(near, far, SAMPLES, generator=generator)
        out = render_rays(field, origins, directions, samples)
        loss = (out.colour - target_colour).square().mean()
        loss = loss + (out.silhouette - target_silhouette).square().mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if attempt > 0:
            best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: all)")
    add_json_option(parser)
    args = parser.parse_args()
    threads = args.threads
    if threads is not None:
        torch.set_num_threads(threads)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {RAYS} rays x {SAMPLES}")
    configs = [
        (f"GridField res {r}, C 12, head 64", lambda r=r: GridField(resolution=r), 3, True)
        for r in (64, 96, 128)
    ]
    configs += [
        (
            "NerfMLPField small (K 10, W 64)",
            lambda: NerfMLPField(n_harmonics=10, width=64),
            3,
            False,
        ),
        ("NerfMLPField paper (K 60, W 256)", lambda: NerfMLPField(), 2, False),
    ]
    fields = []
    for name, make, repeats, is_grid in configs:
        field = make()
        groups = field.parameter_groups(0.1, 3e-3) if is_grid else field.parameters()
        optimiser = torch.optim.Adam(groups, lr=1e-3)
        best = step_time(field, optimiser, repeats)
        rate = RAYS * SAMPLES / best / 1e6
        print(f"{name:34s} {best * 1000:8.1f} ms per step ({rate:.2f} M samples/s)", flush=True)
        fields.append({"name": name, "ms_per_step": best * 1000, "m_samples_per_s": rate})
    save_json("speed.fields", {"rays": RAYS, "samples": SAMPLES, "fields": fields}, args)


if __name__ == "__main__":
    main()
