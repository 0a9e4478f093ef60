"""PnP inside RANSAC on synthetic matches: success, accuracy and time per method and setting.

Usage: .venv/bin/python -m benchmarks.speed.pnp [--trials 5] [--matches 2000] [--noise 0.5]
    [--outliers 0.4 0.7 0.85] [--iterations 100 500 1000] [--thresholds 1 2 4 8]
    [--methods METHOD ...] [--local-optimisation on off]
    [--refine-error object_space|reprojection] [--no-refine] [--json PATH]

Each trial draws a random pose of a 100 mm cube of points about 500 mm in front of a 160x120
camera (f = 300 px), projects the points, adds Gaussian noise of ``--noise`` px per axis and
replaces a fraction of the pixels by uniform random pixels in the image. Trial t uses the same
data for every setting. Prints one row per (outlier ratio, method, iterations, threshold):
success rate (solver success, rotation error < 1 deg and translation error < 1 % of the
distance), median rotation error (deg), median translation error (% of distance), median
inlier recall and precision, and median time (ms, refinement included). The noise is on the
pixels, where the reprojection polish is the right fit; the default polish, the object-space one,
is for noise on the 3D points (`nerffeat_lite.inference.pnp.PnPConfig`). Runs single-threaded
(OpenCV and BLAS) so times compare across machines with background load; asserts nothing.

JSON figures: ``opencv``, ``total_seconds`` and ``rows``, one per cell: ``outliers``, ``method``,
``local_optimisation``, ``iterations``, ``threshold_px``, ``success``, ``rot_deg``,
``trans_pct``, ``recall``, ``precision`` and ``ms``.
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.common import add_json_option, save_json  # noqa: E402
from nerffeat_lite.inference.pnp import METHODS, REFINE_ERRORS, PnPConfig, solve_pnp  # noqa: E402

K = np.array([[300.0, 0.0, 80.0], [0.0, 300.0, 60.0], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT = 160, 120


def make_trial(rng: np.random.Generator, n: int, outlier_ratio: float, noise_px: float):
    """Draw one synthetic problem: points (n, 3) mm, pixels (n, 2), true pose (4, 4), mask (n,)."""
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(rng.normal(size=3))[0]
    pose[:3, 3] = [rng.uniform(-20, 20), rng.uniform(-15, 15), rng.uniform(450, 550)]
    local = rng.uniform(-50.0, 50.0, (n, 3))
    points = local @ pose[:3, :3]  # R^T local: in the camera these sit at local + t
    image = (points @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    pixels = image[:, :2] / image[:, 2:3] + rng.normal(0.0, noise_px, (n, 2))
    outlier = rng.permutation(n) < round(outlier_ratio * n)
    pixels[outlier] = rng.uniform([-0.5, -0.5], [WIDTH - 0.5, HEIGHT - 0.5], (outlier.sum(), 2))
    return points, pixels, pose, ~outlier


def pose_errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Rotation error in degrees and translation error in % of the true distance."""
    cosine = (np.trace(estimate[:3, :3].T @ truth[:3, :3]) - 1.0) / 2.0
    rotation = float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    distance = np.linalg.norm(truth[:3, 3])
    translation = float(100.0 * np.linalg.norm(estimate[:3, 3] - truth[:3, 3]) / distance)
    return rotation, translation


def run_cell(trials, config: PnPConfig) -> dict[str, float]:
    """Solve every trial with one config; return success rate and medians."""
    rot, trans, recall, precision, times, wins = [], [], [], [], [], 0
    for points, pixels, pose, inlier in trials:
        start = time.perf_counter()
        result = solve_pnp(points, pixels, K, config)
        times.append(1000.0 * (time.perf_counter() - start))
        if not np.isfinite(result.pose).all():
            rot.append(180.0)
            trans.append(100.0)
            recall.append(0.0)
            precision.append(0.0)
            continue
        r, t = pose_errors(result.pose, pose)
        rot.append(r)
        trans.append(t)
        hits = inlier[result.inliers].sum()
        recall.append(hits / inlier.sum())
        precision.append(hits / max(len(result.inliers), 1))
        wins += bool(result.success and r < 1.0 and t < 1.0)
    return {
        "success": wins / len(trials),
        "rot_deg": float(np.median(rot)),
        "trans_pct": float(np.median(trans)),
        "recall": float(np.median(recall)),
        "precision": float(np.median(precision)),
        "ms": float(np.median(times)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--matches", type=int, default=2000)
    parser.add_argument("--noise", type=float, default=0.5, help="px per axis on inliers")
    parser.add_argument("--outliers", type=float, nargs="+", default=[0.4, 0.7, 0.85])
    parser.add_argument("--iterations", type=int, nargs="+", default=[100, 500, 1000])
    parser.add_argument("--thresholds", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--no-refine", action="store_true", help="skip the polish on the inliers")
    parser.add_argument("--refine-error", choices=REFINE_ERRORS, default=PnPConfig().refine_error)
    parser.add_argument(
        "--local-optimisation",
        nargs="+",
        type=lambda value: {"on": True, "off": False}[value],
        default=[False],
        metavar="{on,off}",
        help="USAC's sigma-consensus local optimisation, one row per value",
    )
    add_json_option(parser)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    print(
        f"OpenCV {cv2.__version__}, 1 thread; {args.matches} matches, {args.noise} px noise, "
        f"{args.trials} trials per cell, refine={not args.no_refine} ({args.refine_error})"
    )
    print("success: solver ok, rotation < 1 deg, translation < 1 % of distance")
    header = (
        f"{'outl':>5} {'method':>11} {'lo':>3} {'iters':>5} {'thr':>4} {'succ':>5} {'rot deg':>8} "
        f"{'t %':>7} {'recall':>6} {'prec':>5} {'ms':>7}"
    )
    start = time.perf_counter()
    rows = []
    for outlier_ratio in args.outliers:
        rng = np.random.default_rng(0)
        trials = [
            make_trial(rng, args.matches, outlier_ratio, args.noise) for _ in range(args.trials)
        ]
        print(header)
        cells = [
            (method, lo, iterations, threshold)
            for method in args.methods
            for lo in (args.local_optimisation if method == "usac_magsac" else [False])
            for iterations in args.iterations
            for threshold in args.thresholds
        ]
        for method, lo, iterations, threshold in cells:
            config = PnPConfig(
                method=method,
                iterations=iterations,
                reprojection_error_px=threshold,
                refine=not args.no_refine,
                refine_error=args.refine_error,
                local_optimisation=lo,
            )
            cell = run_cell(trials, config)
            print(
                f"{outlier_ratio:5.2f} {method:>11} {'on' if lo else 'off':>3} "
                f"{iterations:5d} {threshold:4.1f} "
                f"{cell['success']:5.2f} {cell['rot_deg']:8.3f} {cell['trans_pct']:7.3f} "
                f"{cell['recall']:6.3f} {cell['precision']:5.3f} {cell['ms']:7.1f}"
            )
            rows.append(
                {
                    "outliers": outlier_ratio,
                    "method": method,
                    "local_optimisation": lo,
                    "iterations": iterations,
                    "threshold_px": threshold,
                    **cell,
                }
            )
    total = time.perf_counter() - start
    print(f"total {total:.1f} s")
    save_json("speed.pnp", {"opencv": cv2.__version__, "total_seconds": total, "rows": rows}, args)


if __name__ == "__main__":
    main()
