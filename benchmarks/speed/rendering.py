"""Volume-rendering throughput on this machine: rays per second for an analytic field.

Usage: .venv/bin/python -m benchmarks.speed.rendering [--json PATH]

Renders a soft sphere (`nerffeat_lite.fields.SoftSphere`) with
`nerffeat_lite.rendering.images.render_image`, best of three renders each. Prints one line per
(image size, samples per ray); asserts nothing.

JSON figures: ``rows``, one per (image size, samples per ray): ``width``, ``height``,
``samples``, ``ms``, ``rays_per_s`` and ``m_samples_per_s``.
"""

import argparse
import time

import torch

from benchmarks.common import add_json_option, save_json
from nerffeat_lite.fields import SoftSphere
from nerffeat_lite.rendering.images import render_image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_json_option(parser)
    args = parser.parse_args()
    torch.manual_seed(0)
    field = SoftSphere(radius=0.6)
    pose = torch.eye(4)
    pose[2, 3] = 3.0
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    rows = []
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
            rows.append(
                {
                    "width": width,
                    "height": height,
                    "samples": n_samples,
                    "ms": best * 1000,
                    "rays_per_s": rays / best,
                    "m_samples_per_s": rays * n_samples / best / 1e6,
                }
            )
    save_json("speed.rendering", {"rows": rows}, args)


if __name__ == "__main__":
    main()
