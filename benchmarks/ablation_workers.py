"""Ablation rows: one after another in this process vs two worker processes of one thread each.

Usage: .venv/bin/python benchmarks/ablation_workers.py [--profile quick|full] [--rows N]

Runs the same rows (gadget with 12, 30, ... training views) twice from an empty temporary cache
(the dataset is generated once beforehand): ``workers=1`` (here, torch's default threads) and
``workers=2`` (one thread each), and prints both wall times and the results' ADD-S, which differ
only by float summation order. Prints figures; asserts nothing.
"""

import argparse
import os
import shutil
import tempfile
import time

import torch

from nerffeat_lite.cache import CACHE_ENV, synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.experiments.ablation import AblationRow, run_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--rows", type=int, default=2)
    args = parser.parse_args()
    config = preset(args.profile)
    rows = [AblationRow(train_views=12 + 18 * k) for k in range(args.rows)]
    base = tempfile.mkdtemp(prefix="ablation-bench-")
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
            adds = ", ".join(f"{r['poses']['rgb']['clean']['adds_recall']:.2f}" for r in results)
            print(
                f"workers={workers} ({threads} thread(s) each): {seconds:6.1f} s for "
                f"{len(rows)} rows; ADD-S clean {adds}"
            )
    finally:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
