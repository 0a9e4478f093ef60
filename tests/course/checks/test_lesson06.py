"""The checks of notebook 06's exercises pass on the reference answers and fail on wrong ones."""

from __future__ import annotations

import numpy as np
import pytest

from nerffeat_lite.course.checks import lesson06
from nerffeat_lite.evaluation.metrics import add, adds


def _eroded(R, r):
    return ((R - r) / R) ** 2


def _dilated(R, r):
    return (R / (R + r)) ** 2


def test_disc_iou_passes_on_the_closed_forms(capsys):
    lesson06.check_disc_iou(_eroded, _dilated)
    assert "Exercise 06.1 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    "eroded, dilated",
    [
        (lambda R, r: (R - r) / R, _dilated),  # a ratio of radii, not of areas
        (_eroded, lambda R, r: ((R - r) / R) ** 2),  # the erosion's formula for a dilation
        (lambda R, r: 1 - r / R, lambda R, r: 1 - r / R),
    ],
)
def test_disc_iou_fails_on_wrong_formulas(eroded, dilated):
    with pytest.raises(AssertionError):
        lesson06.check_disc_iou(eroded, dilated)


def test_disc_mask_is_a_disc():
    disc = lesson06.disc_mask(10)
    assert disc.shape == (41, 41) and disc[20, 20] and not disc[0, 0]
    assert abs(disc.sum() - np.pi * 10**2) / (np.pi * 10**2) < 0.05


def _toy():
    rng = np.random.default_rng(0)
    points = rng.uniform(-50, 50, size=(400, 3)) * np.array([1.0, 0.6, 0.4])
    R = np.eye(3)
    t = np.array([20.0, -10.0, 400.0])
    diameter = float(np.linalg.norm(points.max(0) - points.min(0)))
    return points, R, t, diameter


def _answers(shift):
    points, R, t, diameter = _toy()
    estimate = t + shift * t / np.linalg.norm(t)
    add_error, adds_error = add(R, estimate, R, t, points), adds(R, estimate, R, t, points)
    return points, R, t, diameter, add_error, adds_error


def test_depth_shift_passes_on_the_reference(capsys):
    points, R, t, diameter, add_error, adds_error = _answers(0.2 * 130.0)
    lesson06.check_depth_shift_errors(
        add_error,
        adds_error,
        R,
        t,
        0.2 * 130.0,
        points,
        diameter,
        add_error < 0.1 * diameter,
        adds_error < 0.1 * diameter,
    )
    assert "Exercise 06.2 passed" in capsys.readouterr().out


def test_depth_shift_fails_on_swapped_or_wrong_verdicts():
    shift = 0.2 * 130.0
    points, R, t, diameter, add_error, adds_error = _answers(shift)
    good = (add_error < 0.1 * diameter, adds_error < 0.1 * diameter)
    with pytest.raises(AssertionError, match="ADD-S value"):
        lesson06.check_depth_shift_errors(
            adds_error, adds_error, R, t, shift, points, diameter, *good
        )
    with pytest.raises(AssertionError):
        lesson06.check_depth_shift_errors(
            add_error, add_error, R, t, shift, points, diameter, *good
        )
    with pytest.raises(AssertionError, match="correct"):
        lesson06.check_depth_shift_errors(
            add_error, adds_error, R, t, shift, points, diameter, not good[0], good[1]
        )


def test_recall_step(capsys):
    lesson06.check_recall_step(1 / 40, 6, 40, 0.95, 0.8)
    assert "Exercise 06.3 passed" in capsys.readouterr().out
    with pytest.raises(AssertionError):
        lesson06.check_recall_step(1 / 60, 6, 40, 0.95, 0.8)  # all test views, not the clean ones
    with pytest.raises(AssertionError):
        lesson06.check_recall_step(1 / 40, 5, 40, 0.95, 0.8)
    with pytest.raises(AssertionError, match="whole number"):
        lesson06.check_recall_step(1 / 40, 6.0, 40, 0.95, 0.8)
