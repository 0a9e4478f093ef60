"""Stage-2 step time by torch threads and by where the batches are made (loop or worker process).

Usage: .venv/bin/python -m benchmarks.speed.prefetch [--object gadget] [--steps 100] [--rounds 3]
       [--threads N] [--json PATH]

Trains the full profile's stage 2 for ``--steps`` steps, ``--rounds`` times with each setting,
the settings alternating (so that the machine's load, which drifts on shared cores, hits all
alike), and prints each run's seconds and the mean time per step. The settings:

- one thread, batches made ahead by a worker process;
- ``--threads`` threads (default: torch's), batches made in the loop (the default where no core
  is spare beyond torch's threads, `nerffeat_lite.stage2.prefetch.default_workers`);
- ``--threads`` threads, batches made by a worker.

Runs with the same thread count train the same model (the batch stream does not depend on the
worker); another thread count changes float summation order. Prints figures; asserts nothing.

JSON figures: ``object``, ``steps``, ``settings`` (one per setting: ``label``, ``threads``,
``workers``, ``ms_per_step`` and ``run_seconds``, each run's) and ``same_final_loss`` (with and
without the worker at ``--threads`` threads).
"""

import argparse
import dataclasses

import torch

from benchmarks.common import add_json_option, save_json
from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.stage1.artifacts import stage1_model
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.stage2.train import fit_stage2
from nerffeat_lite.views import load_views


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    add_json_option(parser)
    args = parser.parse_args()
    config = preset("full")
    settings = dataclasses.replace(config.stage2, steps=args.steps)
    root = synthetic_dataset(config.data)
    obj_id = make_object(args.object).obj_id
    stage1, _ = stage1_model(root, obj_id, config.stage1, config.seed)
    views = load_views(root, obj_id, settings.crop_size, segment=False)
    surfaces = surface_maps(stage1, views, settings.surface_samples)
    runs = {
        (1, 1): "1 thread, batches made by a worker",
        (args.threads, 0): f"{args.threads} threads, batches made in the loop",
        (args.threads, 1): f"{args.threads} threads, batches made by a worker",
    }
    seconds = {run: [] for run in runs}
    losses = {run: set() for run in runs}
    for _ in range(args.rounds):
        for threads, workers in runs:
            torch.set_num_threads(threads)
            model = fit_stage2(
                stage1, views, settings, config.seed, False, surfaces, batch_workers=workers
            )
            seconds[threads, workers].append(model.history[-1]["seconds"])
            losses[threads, workers].add(model.history[-1]["loss"])
    settings_figures = []
    for run, label in runs.items():
        times = " ".join(f"{s:.1f}" for s in seconds[run])
        per_step = 1000.0 * sum(seconds[run]) / (len(seconds[run]) * args.steps)
        print(f"{label:40s} {per_step:6.1f} ms/step (runs, s: {times})")
        settings_figures.append(
            {
                "label": label,
                "threads": run[0],
                "workers": run[1],
                "ms_per_step": per_step,
                "run_seconds": seconds[run],
            }
        )
    same = len(losses[args.threads, 0] | losses[args.threads, 1]) == 1
    print(f"same final loss with and without the worker at {args.threads} threads: {same}")
    figures = {
        "object": args.object,
        "steps": args.steps,
        "settings": settings_figures,
        "same_final_loss": same,
    }
    save_json("speed.prefetch", figures, args)


if __name__ == "__main__":
    main()
