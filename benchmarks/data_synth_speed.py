"""Time the default dataset: three objects, 60 train + 60 test views each, at 160x120.

Run: ``.venv/bin/python benchmarks/data_synth_speed.py``. Prints figures only (no asserts); the
budget is under 20 s on 2 CPU cores.
"""

import os
import tempfile
import time
from pathlib import Path

from data_synth import SynthConfig, generate_dataset


def main() -> None:
    """Generate the default dataset into a temporary folder and print wall and per-view time."""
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


if __name__ == "__main__":
    main()
