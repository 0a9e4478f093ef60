"""Time the default dataset: three objects, 60 train + 60 test views each, at 160x120.

Usage: .venv/bin/python -m benchmarks.speed.data_synth [--json PATH]

Generates `data_synth`'s default dataset into a temporary folder. Prints figures only (no
asserts); the budget is under 20 s on 2 CPU cores.

JSON figures: ``views``, ``objects``, ``train_views``, ``test_views``, ``occluded_test_views``,
``width``, ``height``, ``cpus``, ``wall_seconds``, ``ms_per_view`` and ``megabytes``.
"""

import argparse
import os
import tempfile
import time
from pathlib import Path

from benchmarks.common import add_json_option, save_json
from data_synth import SynthConfig, generate_dataset


def main() -> None:
    """Generate the default dataset into a temporary folder and print wall and per-view time."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_json_option(parser)
    args = parser.parse_args()
    config = SynthConfig()
    views = len(config.objects) * config.views_per_object
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        out = generate_dataset(Path(tmp) / "ds", config, progress=False)
        seconds = time.perf_counter() - start
        size_mb = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6
    print(
        f"data_synth: {views} views ({len(config.objects)} objects x {config.train_views} train + "
        f"{config.test_views} test, {config.occluded_test_views} occluded) at "
        f"{config.width}x{config.height} on {os.cpu_count()} CPUs"
    )
    print(
        f"wall {seconds:.2f} s, {1000 * seconds / views:.1f} ms per view, {size_mb:.1f} MB written"
    )
    figures = {
        "views": views,
        "objects": len(config.objects),
        "train_views": config.train_views,
        "test_views": config.test_views,
        "occluded_test_views": config.occluded_test_views,
        "width": config.width,
        "height": config.height,
        "cpus": os.cpu_count(),
        "wall_seconds": seconds,
        "ms_per_view": 1000 * seconds / views,
        "megabytes": size_mb,
    }
    save_json("speed.data_synth", figures, args)


if __name__ == "__main__":
    main()
