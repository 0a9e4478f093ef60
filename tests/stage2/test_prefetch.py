import multiprocessing
import os

import pytest
import torch

from nerffeat_lite.stage2.prefetch import batch_stream, default_workers


class Counter:
    """A batch source with its own random state, as `batch_stream` requires."""

    def __init__(self, seed: int) -> None:
        self.generator = torch.Generator().manual_seed(seed)
        self.calls = 0

    def next(self) -> dict:
        self.calls += 1
        return {"call": torch.tensor(self.calls), "draw": torch.rand(5, generator=self.generator)}


def test_a_worker_makes_the_same_batches_in_the_same_order():
    here = list(batch_stream(Counter(3), 6, workers=0))
    ahead = list(batch_stream(Counter(3), 6, workers=1))
    assert [int(b["call"]) for b in ahead] == [1, 2, 3, 4, 5, 6]
    for a, b in zip(here, ahead, strict=True):
        assert torch.equal(a["draw"], b["draw"])


def test_the_worker_advances_its_copy_and_not_the_source_nor_the_global_state():
    source = Counter(0)
    state = torch.get_rng_state()
    assert len(list(batch_stream(source, 4, workers=1))) == 4
    assert source.calls == 0
    assert torch.equal(torch.get_rng_state(), state)
    assert len(list(batch_stream(source, 4, workers=0))) == 4
    assert source.calls == 4


def test_a_stream_dropped_early_stops_cleanly():
    stream = batch_stream(Counter(0), 1000, workers=1)
    assert int(next(stream)["call"]) == 1
    del stream


def test_default_workers_need_a_spare_cpu_and_fork_support(monkeypatch):
    threads = torch.get_num_threads()
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    try:
        torch.set_num_threads(1)
        assert default_workers() == 0  # one-thread processes run side by side
        torch.set_num_threads(2)
        assert default_workers() == 1
        torch.set_num_threads(4)
        assert default_workers() == 0  # the steps use every CPU
        torch.set_num_threads(2)
        monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
        assert default_workers() == 0  # Windows: no fork, no worker
    finally:
        torch.set_num_threads(threads)


@pytest.mark.parametrize(("count", "workers"), [(-1, 0), (3, 2), (3, -1)])
def test_bad_arguments_are_refused(count, workers):
    with pytest.raises(ValueError):
        batch_stream(Counter(0), count, workers=workers)
