"""Matching time: the whole similarity matrix and its argmax vs `best_matches`' row blocks.

Usage: .venv/bin/python -m benchmarks.speed.matching [--queries 400] [--keys 13129] [--threads N]
       [--rounds 5] [--repeats 50] [--json PATH]

A crop's matched pixels (``--queries``, the inference default ``max_matches``) against a feature
cloud of ``--keys`` points (13,129 for the gadget at the default spacing), 12-d features. Times
the whole ``(M, N)`` matrix with numpy's argmax and
`nerffeat_lite.inference.matching.best_matches` at several block sizes, rounds alternating so the
machine's drifting load hits all alike; checks that every way finds the same matches. Prints ms
per call; asserts nothing.

JSON figures: ``queries``, ``keys``, ``rounds``, ``repeats``, ``same_matches`` (per way: whether
it finds the whole matrix's matches), ``ms_per_call`` (per way: the median over the rounds) and
``rounds_ms`` (per way: each round's ms per call).
"""

import argparse
import time

import numpy as np
import torch

from benchmarks.common import add_json_option, save_json
from nerffeat_lite.inference.matching import best_matches


def whole_matrix(queries: torch.Tensor, keys_t: torch.Tensor) -> np.ndarray:
    return (queries @ keys_t).numpy().argmax(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=400)
    parser.add_argument("--keys", type=int, default=13129)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=50)
    add_json_option(parser)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    generator = torch.Generator().manual_seed(0)
    queries = torch.randn(args.queries, 12, generator=generator)
    keys_t = torch.randn(12, args.keys, generator=generator)
    ways = {"whole matrix": lambda: whole_matrix(queries, keys_t)}
    for rows in (8, 32, 128):
        ways[f"blocks of {rows} rows"] = lambda rows=rows: best_matches(queries, keys_t, rows)[1]
    reference = whole_matrix(queries, keys_t)
    same_matches = {}
    for name, way in ways.items():
        same = np.array_equal(np.asarray(way()), reference)
        same_matches[name] = same
        print(f"{name}: {'same' if same else 'DIFFERENT'} matches")
    times = {name: [] for name in ways}
    for _ in range(args.rounds):
        for name, way in ways.items():
            start = time.perf_counter()
            for _ in range(args.repeats):
                way()
            times[name].append((time.perf_counter() - start) / args.repeats * 1000)
    print(f"{args.queries} queries x {args.keys} keys, {torch.get_num_threads()} threads")
    for name, values in times.items():
        print(f"  {name:18s} {np.median(values):6.2f} ms per call (median of {args.rounds} rounds)")
    figures = {
        "queries": args.queries,
        "keys": args.keys,
        "rounds": args.rounds,
        "repeats": args.repeats,
        "same_matches": same_matches,
        "ms_per_call": {name: np.median(values) for name, values in times.items()},
        "rounds_ms": times,
    }
    save_json("speed.matching", figures, args)


if __name__ == "__main__":
    main()
