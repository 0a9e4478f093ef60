"""Training batches made ahead in a worker process, so that augmentation runs beside the steps.

A stage-2 step spends about a fifth of its time augmenting its batch (kornia's affine warp,
colour jitter and blur on 8 crops). Where a core is spare beyond the steps' threads,
`batch_stream` moves the batch making onto it: one DataLoader worker (forked, one torch thread)
calls ``source.next()`` ahead of the training loop. The stream is the same with and without the
worker, because ``source.next()`` draws only from the source's own random state
(`nerffeat_lite.stage2.train.TrainingBatches`), which the fork copies.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from typing import Any, Protocol

import torch
from torch.utils.data import DataLoader, IterableDataset

__all__ = ["BatchSource", "batch_stream", "default_workers"]

PREFETCH_BATCHES = 4
"""Batches the worker keeps ready (each ~0.5 MB for 8 crops of 64 px)."""


class BatchSource(Protocol):
    """Anything with a deterministic ``next()`` that draws only from its own random state."""

    def next(self) -> Any: ...


class _Batches(IterableDataset):
    def __init__(self, source: BatchSource, count: int) -> None:
        self.source, self.count = source, count

    def __iter__(self) -> Iterator[Any]:
        for _ in range(self.count):
            yield self.source.next()


def default_workers() -> int:
    """1 where the machine has a CPU beyond torch's threads, which run the steps, and processes
    can fork, else 0.

    Without a spare CPU the worker competes with the steps and slows them (see
    docs/decisions.md). A one-thread process (`nerffeat_lite.experiments.ablation`'s workers)
    gets none either, and Windows cannot fork (a spawned worker would re-import everything and
    copy the views).
    """
    can_fork = "fork" in multiprocessing.get_all_start_methods()
    threads = torch.get_num_threads()
    return 1 if can_fork and 1 < threads < (os.cpu_count() or 1) else 0


def batch_stream(source: BatchSource, count: int, workers: int | None = None) -> Iterator[Any]:
    """The next ``count`` batches of ``source``, made ahead by a worker process or here.

    Args:
        source: the batch maker; with a worker, ``source`` itself is not advanced (the worker
            draws from its copy).
        count: number of batches.
        workers: 0 (make each batch when it is asked for) or 1 (a forked worker makes them
            ahead); None: `default_workers`.

    Returns:
        An iterator over the batches; dropping it early stops the worker.
    """
    workers = default_workers() if workers is None else workers
    if workers not in (0, 1):
        raise ValueError(f"workers must be 0, 1 or None, got {workers}")
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    if workers == 0 or count == 0:
        return (source.next() for _ in range(count))
    loader = DataLoader(
        _Batches(source, count),
        batch_size=None,
        num_workers=1,
        prefetch_factor=PREFETCH_BATCHES,
        multiprocessing_context="fork",
        generator=torch.Generator(),  # its worker seed is not drawn from the global generator
    )
    return iter(loader)
