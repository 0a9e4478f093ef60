"""Checks of notebook 06's exercises (the ablations): mask IoU of an eroded disc, ADD and ADD-S of
a pose that is wrong only in depth, and the step by which one test view moves a recall."""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np

from nerffeat_lite.course.exercise import assert_close, passed
from nerffeat_lite.evaluation.metrics import add, adds
from nerffeat_lite.experiments.mask_errors import degrade_mask

__all__ = ["check_depth_shift_errors", "check_disc_iou", "check_recall_step", "disc_mask"]


def disc_mask(radius: int, size: int | None = None) -> np.ndarray:
    """A ``(size, size)`` bool image of a filled disc of ``radius`` pixels at its centre."""
    size = 2 * radius + 21 if size is None else size
    image = np.zeros((size, size), np.uint8)
    cv2.circle(image, (size // 2, size // 2), radius, 1, thickness=-1)
    return image.astype(bool)


def _pixel_iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def check_disc_iou(
    eroded_iou: Callable[[float, float], float], dilated_iou: Callable[[float, float], float]
) -> None:
    """Exercise 06.1: closed forms of the IoU between a disc of radius ``R`` and the same disc
    eroded / dilated by ``r`` (``r < R``), checked against the exact formulas and against pixel
    masks made by `degrade_mask`."""
    cases = [(30.0, 2.0), (12.0, 3.0), (50.0, 1.0), (8.0, 4.0)]
    for R, r in cases:
        assert_close(f"eroded_iou({R:g}, {r:g})", eroded_iou(R, r), ((R - r) / R) ** 2, atol=1e-9)
        assert_close(f"dilated_iou({R:g}, {r:g})", dilated_iou(R, r), (R / (R + r)) ** 2, atol=1e-9)
    # The same figures from pixels: a rasterised disc, degraded by the package.
    R, r = 30, 2
    disc = disc_mask(R)
    measured = {
        kind: _pixel_iou(disc, degrade_mask(disc, kind, radius=r)) for kind in ("eroded", "dilated")
    }
    for kind, formula in (("eroded", eroded_iou), ("dilated", dilated_iou)):
        if abs(formula(R, r) - measured[kind]) > 0.02:
            raise AssertionError(
                f"{kind}_iou({R}, {r}) = {formula(R, r):.3f}, but the pixel masks give "
                f"{measured[kind]:.3f}: the IoU is a ratio of areas (pi R^2), not of radii"
            )
    passed(
        "06.1",
        f"a disc of radius {R} px loses IoU {1 - measured['eroded']:.3f} to an erosion of {r} px "
        f"(formula {1 - eroded_iou(R, r):.3f})",
    )


def check_depth_shift_errors(
    add_error: float,
    adds_error: float,
    R: np.ndarray,
    t: np.ndarray,
    shift_mm: float,
    points: np.ndarray,
    diameter: float,
    add_correct: bool,
    adds_correct: bool,
) -> None:
    """Exercise 06.2: ADD and ADD-S (mm) of the estimate ``(R, t + shift_mm * t / |t|)`` against
    the truth ``(R, t)`` (a pose wrong only in its distance along the viewing ray), and whether
    each is correct at 0.1 diameter."""
    estimate = t + shift_mm * t / np.linalg.norm(t)
    expected_add = add(R, estimate, R, t, points)
    expected_adds = adds(R, estimate, R, t, points)
    if math.isclose(float(add_error), expected_adds, rel_tol=1e-3) and not math.isclose(
        expected_add, expected_adds, rel_tol=1e-3
    ):
        raise AssertionError(
            "add_error holds the ADD-S value: ADD pairs each model point with *itself* in the "
            "other pose, ADD-S with its nearest neighbour"
        )
    assert_close("add_error (mm)", add_error, expected_add, atol=1e-3, rtol=1e-6)
    assert_close("adds_error (mm)", adds_error, expected_adds, atol=1e-3, rtol=1e-4)
    for name, got, error in (
        ("add_correct", add_correct, expected_add),
        ("adds_correct", adds_correct, expected_adds),
    ):
        if bool(got) != (error < 0.1 * diameter):
            raise AssertionError(
                f"{name} should be {error < 0.1 * diameter}: an error counts as correct when it "
                f"is below 0.1 diameter ({0.1 * diameter:.1f} mm), and it is {error:.1f} mm"
            )
    passed(
        "06.2",
        f"a depth error of {shift_mm / diameter:.2f} d is ADD {expected_add / diameter:.2f} d "
        f"but ADD-S {expected_adds / diameter:.2f} d",
    )


def check_recall_step(step: float, views_apart: int, count: int, recall_a: float, recall_b: float):
    """Exercise 06.3: the recall step of one test view out of ``count`` and how many views two
    recalls are apart."""
    assert_close("step", step, 1.0 / count, atol=1e-12)
    expected = round(abs(recall_a - recall_b) * count)
    if not isinstance(views_apart, int | np.integer):
        raise AssertionError(
            f"views_apart must be a whole number of views (int), got {type(views_apart).__name__}"
        )
    if int(views_apart) != expected:
        raise AssertionError(
            f"views_apart is {views_apart}, expected {expected}: the difference of the two "
            f"recalls divided by the step, rounded"
        )
    passed("06.3", f"one of {count} views moves a recall by {step:.3f}; these are {expected} apart")
