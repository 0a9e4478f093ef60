"""Metrics that a notebook reports to the series runner (`nerffeat_lite.experiments.series`)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from nerffeat_lite.atomic import atomic_write

__all__ = ["OUTPUT_ENV", "record_metrics"]

OUTPUT_ENV = "NERFFEAT_OUTPUT"


def record_metrics(notebook: str, metrics: dict[str, float]) -> dict[str, float]:
    """Save a notebook's headline figures as JSON for the series summary.

    The file goes to ``$NERFFEAT_OUTPUT/metrics/<notebook>.json`` when the series runner set that
    variable; otherwise nothing is written (interactive use).

    Args:
        notebook: notebook stem, e.g. ``"01_volume_rendering"``.
        metrics: name -> finite number.

    Returns:
        ``metrics`` unchanged, so a notebook can display it.
    """
    for name, value in metrics.items():
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"metric {name!r} must be a finite number, got {value!r}")
    folder = os.environ.get(OUTPUT_ENV)
    if folder:
        path = Path(folder) / "metrics" / f"{notebook}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path) as file:
            file.write(json.dumps(metrics, indent=2, sort_keys=True))
    return metrics
