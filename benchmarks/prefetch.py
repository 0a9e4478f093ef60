"""Stage-2 step time with the batches made in the loop vs ahead by a worker process.

Usage: .venv/bin/python benchmarks/prefetch.py [--object gadget] [--steps 100] [--rounds 6]

Trains the full profile's stage 2 for ``--steps`` steps, ``--rounds`` times with each setting,
alternating (so that the machine's load, which drifts on shared cores, hits both alike), and
prints each run's seconds and the mean time per step. Both settings train the same model (the
batch stream does not depend on the worker). Prints figures; asserts nothing.
"""

import argparse
import dataclasses
import time

from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.stage1_artifacts import stage1_model
from nerffeat_lite.stage2 import fit_stage2
from nerffeat_lite.surface import surface_maps
from nerffeat_lite.views import load_views


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=6)
    args = parser.parse_args()
    config = preset("full")
    settings = dataclasses.replace(config.stage2, steps=args.steps)
    root = synthetic_dataset(config.data)
    obj_id = make_object(args.object).obj_id
    stage1, _ = stage1_model(root, obj_id, config.stage1, config.seed)
    views = load_views(root, obj_id, settings.crop_size, segment=False)
    surfaces = surface_maps(stage1, views, settings.surface_samples)
    seconds = {0: [], 1: []}
    losses = {0: set(), 1: set()}
    for round_ in range(2 * args.rounds):
        workers = round_ % 2
        start = time.perf_counter()
        model = fit_stage2(
            stage1, views, settings, config.seed, False, surfaces, batch_workers=workers
        )
        seconds[workers].append(time.perf_counter() - start)
        losses[workers].add(model.history[-1]["loss"])
    for workers, label in ((0, "batches made in the loop"), (1, "batches made by a worker")):
        runs = " ".join(f"{s:.1f}" for s in seconds[workers])
        per_step = 1000.0 * sum(seconds[workers]) / (len(seconds[workers]) * args.steps)
        print(f"{label}: {per_step:.1f} ms/step (runs, s: {runs})")
    print(f"same final loss in every run: {len(losses[0] | losses[1]) == 1}")


if __name__ == "__main__":
    main()
