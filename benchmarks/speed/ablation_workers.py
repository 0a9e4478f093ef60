"""Ablation rows: one after another in this process vs two worker processes of one thread each.

Usage: .venv/bin/python -m benchmarks.speed.ablation_workers [--profile quick|full] [--rows N]
       [--json PATH]

Runs the same rows (gadget with 12, 30, ... training views) twice from an empty temporary cache
(the dataset is generated once beforehand): ``workers=1`` (here, torch's default threads) and
``workers=2`` (one thread each), and prints both wall times and the results' ADD-S, which differ
only by float summation order. Prints figures; asserts nothing.

JSON figures: ``profile``, ``rows`` (their training views) and ``runs``, one per worker count:
``workers``, ``threads_each``, ``seconds`` and ``adds_clean`` (each row's ADD-S recall on the
clean views).
"""

import argparse
import os
import shutil
import tempfile
import time

import torch

from benchmarks.common import add_json_option, save_json
from nerffeat_lite.cache import CACHE_ENV, synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.experiments.ablation import AblationRow, run_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--rows", type=int, default=2)
    add_json_option(parser)
    args = parser.parse_args()
    config = preset(args.profile)
    rows = [AblationRow(train_views=12 + 18 * k) for k in range(args.rows)]
    base = tempfile.mkdtemp(prefix="ablation-bench-")
    runs = []
    try:
        os.environ[CACHE_ENV] = os.path.join(base, "data")
        dataset = synthetic_dataset(config.data, progress=False)
        for workers in (1, 2):
            cache = os.path.join(base, f"workers{workers}")
            shutil.copytree(dataset.parent, os.path.join(cache, "datasets"))
            os.environ[CACHE_ENV] = cache
            start = time.perf_counter()
            results = run_rows(rows, config, workers=workers, progress=False)
            seconds = time.perf_counter() - start
            threads = torch.get_num_threads() if workers == 1 else 1
            recalls = [r["poses"]["rgb"]["clean"]["adds_recall"] for r in results]
            adds = ", ".join(f"{recall:.2f}" for recall in recalls)
            print(
                f"workers={workers} ({threads} thread(s) each): {seconds:6.1f} s for "
                f"{len(rows)} rows; ADD-S clean {adds}"
            )
            runs.append(
                {
                    "workers": workers,
                    "threads_each": threads,
                    "seconds": seconds,
                    "adds_clean": recalls,
                }
            )
    finally:
        shutil.rmtree(base, ignore_errors=True)
    figures = {
        "profile": args.profile,
        "rows": [row.train_views for row in rows],
        "runs": runs,
    }
    save_json("speed.ablation_workers", figures, args)


if __name__ == "__main__":
    main()
