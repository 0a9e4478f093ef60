"""Checks of the exercises of ``01_volume_rendering``: compositing, the slab's quantile depth and
the effect of the number of samples.

Each check recomputes the answer independently (the package's renderer, a finely sampled ray
with the package's quantile depth, the sample count of a constant slab counted by hand) and
raises ``AssertionError`` with a hint when the learner's answer differs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch

from nerffeat_lite.course.exercise import assert_close, passed
from nerffeat_lite.rendering.sampling import RaySamples
from nerffeat_lite.rendering.volume import compositing_weights, quantile_depth, render_rays

__all__ = ["check_composite", "check_quantile_depth", "check_sample_count_errors"]


def _close(got, expected, atol: float) -> bool:
    got = torch.as_tensor(got, dtype=torch.float64)
    expected = torch.as_tensor(expected, dtype=torch.float64)
    return got.shape == expected.shape and bool(torch.allclose(got, expected, atol=atol, rtol=0))


def check_composite(
    field, origins, directions, samples: RaySamples, background, silhouette, depth, colour
) -> None:
    """Exercise 01.1: silhouette, expected depth and colour composited by hand along rays.

    Args:
        field: the field the rays cross (called as ``field(points, unit_directions)``).
        origins, directions: ``(R, 3)`` rays (z-normalised directions).
        samples: the ``(R, N)`` intervals.
        background: ``(3,)`` colour behind the object.
        silhouette: the learner's ``(R,)`` silhouettes.
        depth: the learner's ``(R,)`` expected depths.
        colour: the learner's ``(R, 3)`` colours over the background.
    """
    expected = render_rays(field, origins, directions, samples, background=background)
    points = origins[:, None, :] + samples.points[..., None] * directions[:, None, :]
    output = field(points, torch.nn.functional.normalize(directions, dim=-1)[:, None, :])
    unit_weights, _ = compositing_weights(output.density, samples.lengths)
    if not _close(silhouette, expected.silhouette, 1e-9) and _close(
        silhouette, unit_weights.sum(-1), 1e-9
    ):
        raise AssertionError(
            "silhouette: the rays are z-normalised, not unit length; integrate the density over "
            "the world lengths delta_i * |d|"
        )
    assert_close("silhouette", silhouette, expected.silhouette, atol=1e-9, rtol=0.0)
    if not _close(depth, expected.depth, 1e-9) and _close(
        depth, (expected.weights * samples.points).sum(-1), 1e-9
    ):
        raise AssertionError(
            "depth: sum_i w_i s_i is the depth weighted by the silhouette; divide it by S"
        )
    assert_close("expected depth", depth, expected.depth, atol=1e-9, rtol=0.0)
    if not _close(colour, expected.colour, 1e-9):
        without = expected.colour - (1.0 - expected.silhouette)[:, None] * background
        if _close(colour, without, 1e-9):
            raise AssertionError(
                "colour: add the background that the light left over shows, (1 - S) * background"
            )
    assert_close("colour", colour, expected.colour, atol=1e-9, rtol=0.0)
    passed(
        "01.1", f"{len(origins)} rays match render_rays (silhouettes {_range(expected.silhouette)})"
    )


def _range(values: torch.Tensor) -> str:
    return f"{values.min().item():.3f} to {values.max().item():.3f}"


def _fine_quantile(sigma: float, s0: float, length: float, q: float, bins: int = 8192) -> float:
    """The ``q`` depth quantile of a constant slab from a finely sampled ray (the package's)."""
    edges = torch.linspace(s0, s0 + length, bins + 1, dtype=torch.float64)[None]
    samples = RaySamples(edges[:, :-1], edges[:, 1:], (edges[:, :-1] + edges[:, 1:]) / 2)
    weights, transmittance = compositing_weights(
        torch.full_like(samples.points, sigma), samples.lengths
    )
    return quantile_depth(weights, samples, 1.0 - transmittance[:, -1], q).item()


#: (sigma, s0, L, q) cases of exercise 01.2: opaque, half-transparent and faint slabs.
QUANTILE_CASES = (
    (2.0, 2.5, 1.0, 0.5),
    (2.0, 2.5, 1.0, 0.25),
    (0.3, 1.0, 2.0, 0.5),
    (12.0, 0.0, 1.0, 0.9),
)


def check_quantile_depth(quantile_depth_of_slab: Callable[[float, float, float, float], float]):
    """Exercise 01.2: ``quantile_depth_of_slab(sigma, s0, L, q)`` in closed form.

    The function is evaluated on `QUANTILE_CASES` and compared with the package's
    `quantile_depth` on a ray through the slab cut into 8192 bins.
    """
    for sigma, s0, length, q in QUANTILE_CASES:
        got = float(quantile_depth_of_slab(sigma, s0, length, q))
        expected = _fine_quantile(sigma, s0, length, q)
        if abs(got - expected) > 1e-6:
            opaque = s0 - math.log(1.0 - q) / sigma
            hint = ""
            if math.isclose(got, opaque, abs_tol=1e-9):
                hint = (
                    " (that is the quantile of an infinitely deep slab: normalise the accumulated"
                    " weight by the silhouette 1 - exp(-sigma L))"
                )
            raise AssertionError(
                f"quantile depth for sigma={sigma}, s0={s0}, L={length}, q={q}: {got:.6f} "
                f"instead of {expected:.6f}{hint}"
            )
    passed("01.2", f"{len(QUANTILE_CASES)} slabs agree with quantile_depth on a fine ray")


def slab_sample_errors(
    sample_counts: Sequence[int], sigma: float = 2.0, slab: tuple[float, float] = (-0.4, 0.7)
) -> np.ndarray:
    """Silhouette errors of the slab of exercise 01.3, counted without the renderer.

    The ray runs along z through the cube ``[-1, 1]^3``, cut into ``N`` equal bins sampled at
    their centres ``z_k = -1 + (2 k + 1) / N``; a bin counts as inside the slab when its centre
    is, so the rendered path length is ``(number of centres inside) * 2 / N``.
    """
    errors = []
    for n in sample_counts:
        centres = -1.0 + (2.0 * np.arange(n) + 1.0) / n
        inside = np.count_nonzero((centres >= slab[0]) & (centres <= slab[1]))
        rendered = 1.0 - math.exp(-sigma * inside * 2.0 / n)
        errors.append(abs(rendered - (1.0 - math.exp(-sigma * (slab[1] - slab[0])))))
    return np.array(errors)


def check_sample_count_errors(
    sample_counts: Sequence[int],
    errors,
    sigma: float = 2.0,
    slab: tuple[float, float] = (-0.4, 0.7),
) -> None:
    """Exercise 01.3: ``errors[k]`` must be ``|S_rendered - S_closed|`` with ``sample_counts[k]``.

    See `slab_sample_errors` for the independent count.
    """
    expected = slab_sample_errors(sample_counts, sigma, slab)
    got = np.asarray(torch.as_tensor(errors, dtype=torch.float64))
    if (
        got.shape == expected.shape
        and np.allclose(np.abs(got), expected, atol=1e-9)
        and not np.allclose(got, expected, atol=1e-9)
    ):
        raise AssertionError("errors: report the absolute difference |S_rendered - S_closed|")
    assert_close("silhouette errors", got, expected, atol=1e-9, rtol=0.0)
    bound = 2.0 * sigma / np.asarray(sample_counts, dtype=np.float64)
    assert (expected <= bound + 1e-12).all()
    passed("01.3", "every error is below sigma times one bin length, 2 sigma / N")
