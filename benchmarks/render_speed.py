"""Volume-rendering throughput on this machine: rays per second for an analytic field.

Usage: .venv/bin/python benchmarks/render_speed.py
Prints one line per (image size, samples per ray); asserts nothing.
"""

import time

import torch

from nerffeat_lite.fields import SoftSphere
from nerffeat_lite.rendering.images import render_image


def main() -> None:
    torch.manual_seed(0)
    field = SoftSphere(radius=0.6)
    pose = torch.eye(4)
    pose[2, 3] = 3.0
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    for width, height in ((80, 60), (160, 120)):
        K = torch.tensor(
            [[1.2 * width, 0, (width - 1) / 2], [0, 1.2 * width, (height - 1) / 2], [0, 0, 1.0]]
        )
        for n_samples in (32, 64, 128):
            best = float("inf")
            for _ in range(3):
                start = time.perf_counter()
                render_image(field, K, pose, height, width, [-1.0] * 3, [1.0] * 3, n_samples)
                best = min(best, time.perf_counter() - start)
            rays = width * height
            print(
                f"{width}x{height}, {n_samples:3d} samples: {best * 1000:7.1f} ms "
                f"({rays / best:,.0f} rays/s, {rays * n_samples / best / 1e6:.1f} M samples/s)"
            )


if __name__ == "__main__":
    main()
