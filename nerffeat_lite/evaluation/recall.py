"""Recalls of BOP pose errors: the fraction below thresholds, average recalls and summaries.

An error counts as correct when it is strictly below the threshold. ADD, ADD-S and MSSD are
divided by the object diameter first, MSPD is multiplied by ``640 / image_width``; the average
recall (AR) of MSSD is the mean recall over the thresholds 0.05, 0.10, ..., 0.50 (fractions of
the diameter), that of MSPD over 5, 10, ..., 50 px (for a 640 px wide image). The errors
themselves are computed by :mod:`nerffeat_lite.evaluation.metrics`.

BOP's headline AR is the mean of AR_VSD, AR_MSSD and AR_MSPD; VSD needs a depth renderer and is not
computed here, so :func:`summarise`'s ``ar`` averages only AR_MSSD and AR_MSPD.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from nerffeat_lite.evaluation.metrics import PoseErrors

__all__ = [
    "ADD_THRESHOLD",
    "MSPD_THRESHOLDS_PX",
    "MSSD_THRESHOLDS",
    "average_recall_mspd",
    "average_recall_mssd",
    "recall_at",
    "summarise",
]

#: ADD and ADD-S are correct below this fraction of the object diameter.
ADD_THRESHOLD = 0.1

#: MSSD thresholds, fractions of the object diameter (BOP19: ``arange(0.05, 0.51, 0.05)``).
MSSD_THRESHOLDS = np.arange(0.05, 0.51, 0.05)
MSSD_THRESHOLDS.setflags(write=False)

#: MSPD thresholds in pixels for a 640 px wide image (BOP19: ``arange(5, 51, 5)``).
MSPD_THRESHOLDS_PX = np.arange(5, 51, 5).astype(np.float64)
MSPD_THRESHOLDS_PX.setflags(write=False)

#: The image width MSPD thresholds are given for; other widths scale them by ``width / 640``.
_REFERENCE_WIDTH = 640.0


def _positive(value: float, name: str) -> float:
    """``value`` as a float if finite and positive, else ValueError naming ``name``."""
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and positive, got {value!r}")
    return value


def recall_at(errors: ArrayLike, thresholds: ArrayLike) -> np.ndarray:
    """Fraction of errors strictly below each threshold (BOP counts ``error < threshold``).

    Args:
        errors: (M,) errors, M >= 1; ``inf`` stands for a missing estimate (never correct).
        thresholds: (T,) thresholds in the errors' unit.

    Returns:
        (T,) float64 recalls in [0, 1].

    Raises:
        ValueError: If ``errors`` is not a non-empty 1-D array, contains NaN, or ``thresholds``
            is not 1-D.
    """
    errors = np.asarray(errors, dtype=np.float64)
    thresholds = np.asarray(thresholds, dtype=np.float64)
    if errors.ndim != 1 or errors.size == 0:
        raise ValueError(f"errors must have shape (M,) with M >= 1, got {errors.shape}")
    if np.isnan(errors).any():
        raise ValueError("errors must not contain NaN")
    if thresholds.ndim != 1:
        raise ValueError(f"thresholds must have shape (T,), got {thresholds.shape}")
    return (errors[None, :] < thresholds[:, None]).mean(axis=1)


def average_recall_mssd(errors_mm: ArrayLike, diameter: float) -> float:
    """AR_MSSD: mean recall of ``error / diameter`` over :data:`MSSD_THRESHOLDS`.

    Args:
        errors_mm: (M,) MSSD errors, mm (``inf`` for a missing estimate).
        diameter: The object diameter, mm.

    Returns:
        The average recall in [0, 1].

    Raises:
        ValueError: If ``diameter`` is not positive, or ``errors_mm`` as in :func:`recall_at`.
    """
    diameter = _positive(diameter, "diameter")
    errors = np.asarray(errors_mm, dtype=np.float64) / diameter
    return float(recall_at(errors, MSSD_THRESHOLDS).mean())


def average_recall_mspd(errors_px: ArrayLike, image_width: float) -> float:
    """AR_MSPD: mean recall of ``error * 640 / image_width`` over :data:`MSPD_THRESHOLDS_PX`.

    Equivalently, the thresholds are ``r * (5, 10, ..., 50)`` px with ``r = image_width / 640``.

    Args:
        errors_px: (M,) MSPD errors, pixels (``inf`` for a missing estimate).
        image_width: Width of the evaluated images, pixels.

    Returns:
        The average recall in [0, 1].

    Raises:
        ValueError: If ``image_width`` is not positive, or ``errors_px`` as in :func:`recall_at`.
    """
    image_width = _positive(image_width, "image_width")
    errors = np.asarray(errors_px, dtype=np.float64) * (_REFERENCE_WIDTH / image_width)
    return float(recall_at(errors, MSPD_THRESHOLDS_PX).mean())


def summarise(
    errors: Sequence[PoseErrors], diameter: float, image_width: float
) -> dict[str, float | int]:
    """Recalls and average recalls of one object's estimates (one per image).

    Args:
        errors: One :class:`~nerffeat_lite.evaluation.metrics.PoseErrors` per ground-truth
            instance, at least one (``PoseErrors.missing()`` for an instance without an
            estimate).
        diameter: The object diameter, mm.
        image_width: Width of the images, pixels.

    Returns:
        ``add_recall`` and ``adds_recall`` (fraction with ADD / ADD-S < 0.1 diameter),
        ``ar_mssd``, ``ar_mspd``, ``ar`` (their mean; BOP's AR also averages in AR_VSD, which is
        not computed here, so ``ar`` is not comparable with published BOP scores) and ``count``.

    Raises:
        ValueError: If ``errors`` is empty or holds NaN, or ``diameter`` or ``image_width`` is not
            positive.
    """
    errors = list(errors)
    if not errors:
        raise ValueError("errors must hold at least one PoseErrors")
    diameter = _positive(diameter, "diameter")
    table = {
        name: np.array([getattr(e, name) for e in errors], dtype=np.float64)
        for name in ("add", "adds", "mssd", "mspd")
    }
    ar_mssd = average_recall_mssd(table["mssd"], diameter)
    ar_mspd = average_recall_mspd(table["mspd"], image_width)
    return {
        "add_recall": float(recall_at(table["add"] / diameter, [ADD_THRESHOLD])[0]),
        "adds_recall": float(recall_at(table["adds"] / diameter, [ADD_THRESHOLD])[0]),
        "ar_mssd": ar_mssd,
        "ar_mspd": ar_mspd,
        "ar": (ar_mssd + ar_mspd) / 2.0,
        "count": len(errors),
    }
