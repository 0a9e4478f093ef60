"""Wall-clock time per named step, added up when a step runs several times."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["StepTimer"]


class StepTimer:
    """Seconds spent in each named step since the timer was made.

    Example:
        >>> timer = StepTimer("mask", "cnn")
        >>> with timer("mask"):
        ...     pass
        >>> sorted(timer.finish())
        ['cnn', 'mask', 'total']
    """

    def __init__(self, *steps: str) -> None:
        self.start = time.perf_counter()
        self.seconds = dict.fromkeys(steps, 0.0)

    @contextmanager
    def __call__(self, step: str) -> Iterator[None]:
        """Time the block, adding it to ``step``'s seconds."""
        clock = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[step] = self.seconds.get(step, 0.0) + time.perf_counter() - clock

    def finish(self) -> dict[str, float]:
        """The seconds per step, with ``total`` (since the timer was made) added."""
        self.seconds["total"] = time.perf_counter() - self.start
        return self.seconds
