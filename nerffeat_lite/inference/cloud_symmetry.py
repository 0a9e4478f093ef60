"""The rotations that map the learned feature cloud onto itself, found without symmetry labels.

Trained without symmetry labels, a symmetric object's feature field gives symmetric surface points
nearly the same feature: the CNN cannot tell them apart, so InfoNCE pulls their features together
(notebook 05). The cloud then shows the symmetry, and `find_cloud_symmetry` recovers it from the
points and features alone:

1. Twins: each of at most ``max_points`` of the cloud's points (evenly subsampled) is paired
   with the cloud point whose feature is most like its own (largest cosine) among those at
   least ``far`` of the cloud's extent away; the ``keep`` fraction of pairs with the largest
   cosines is kept.
2. Axis: a rotation moves each point to its twin along a chord perpendicular to the axis, and the
   axis lies in every chord's perpendicular bisector plane. The axis is the direction least present
   among the unit chords (the last right-singular vector) through the point nearest to all the
   bisector planes (least squares).
3. Angles: each rotation about that axis, in steps of ``step_deg``, is scored by the fraction of
   the subsampled points that it moves to within ``reach`` of a cloud point whose feature agrees
   with theirs (cosine at least ``agree``); ``reach`` is ``reach_spacings`` times the cloud's median
   nearest-neighbour distance. That fraction is corrected for chance, ``(f - c) / (1 - c)``, where
   ``c`` is the fraction of random pairs of points at least ``far`` apart whose features agree:
   features that tell few points apart (a poorly trained field) agree everywhere, and every
   rotation would land points on agreeing ones. The identity scores about 1.
4. Symmetry: when every step scores at least ``accept``, the symmetry is continuous (the orbit is
   sampled at ``orbit`` evenly spaced angles); otherwise each run of neighbouring accepted angles
   gives its best-scoring angle, a discrete turn. Only the identity accepted: no symmetry.

Only rotations about one axis are searched (a turntable's symmetries; a flip about a second axis
is not). An addition to the paper, which leaves symmetric objects to the CNN's bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "CloudSymmetry",
    "SymmetrySearch",
    "chance_agreement",
    "find_cloud_symmetry",
    "symmetry_axis",
]


@dataclass(frozen=True)
class SymmetrySearch:
    """Settings of `find_cloud_symmetry` (see the module docstring for each step).

    Attributes:
        far: least twin distance, a fraction of the cloud's largest extent (default 0.3).
        keep: fraction of the twin pairs kept for the axis (default 0.5).
        step_deg: angle step of the scored rotations, degrees, dividing 360 (default 5).
        reach_spacings: ``reach`` in median nearest-neighbour distances of the cloud (1.5).
        agree: least feature cosine for a moved point to count as landing on itself (0.9).
        accept: least chance-corrected score of a symmetric rotation (default 0.25); it lies
            below the trained objects' true turns and above their other angles (see
            docs/decisions.md).
        chance_pairs: random partners per searched point for the chance level (default 64).
        orbit: rotations sampled for a continuous symmetry, the identity included (default 72).
        max_points: most cloud points searched (default 2000; the twins' cost grows with their
            square).
    """

    far: float = 0.3
    keep: float = 0.5
    step_deg: float = 5.0
    reach_spacings: float = 1.5
    agree: float = 0.9
    accept: float = 0.25
    orbit: int = 72
    max_points: int = 2000
    chance_pairs: int = 64

    def __post_init__(self) -> None:
        for name in ("far", "keep", "agree", "accept"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {value}")
        steps = 360.0 / self.step_deg if self.step_deg > 0 else 0.0
        if not (steps >= 2 and abs(steps - round(steps)) < 1e-9):
            raise ValueError(f"step_deg must divide 360 at least twice, got {self.step_deg}")
        if not self.reach_spacings > 0:
            raise ValueError(f"reach_spacings must be positive, got {self.reach_spacings}")
        if self.orbit < 2:
            raise ValueError(f"orbit must be at least 2, got {self.orbit}")
        if self.max_points < 8:
            raise ValueError(f"max_points must be at least 8, got {self.max_points}")
        if self.chance_pairs < 1:
            raise ValueError(f"chance_pairs must be at least 1, got {self.chance_pairs}")


@dataclass
class CloudSymmetry:
    """What `find_cloud_symmetry` found.

    Attributes:
        axis: ``(3,)`` unit axis direction (object frame).
        centre: ``(3,)`` the axis point nearest the origin (mm).
        angles_deg: ``(A,)`` the scored angles, degrees; scores: ``(A,)`` their chance-corrected
            scores (at most 1; 0 or below: no better than chance).
        chance: the fraction of random far pairs of points whose features agree.
        continuous: whether every scored angle was accepted.
        turns_deg: ``(S,)`` the symmetry's angles, 0 first: the ``orbit`` samples when continuous,
            the discrete turns otherwise (``[0]``: no symmetry found).
        chord_singular_values: ``(3,)`` the singular values of the twins' unit chords (a small
            last one: the chords share a perpendicular axis; `symmetry_axis`).
    """

    axis: np.ndarray
    centre: np.ndarray
    angles_deg: np.ndarray
    scores: np.ndarray
    chance: float
    continuous: bool
    turns_deg: np.ndarray
    chord_singular_values: np.ndarray

    @property
    def found(self) -> bool:
        """Whether any rotation besides the identity maps the cloud onto itself."""
        return len(self.turns_deg) > 1

    def rotations(self) -> np.ndarray:
        """``(S, 3, 3)`` the rotation matrices of ``turns_deg`` about the axis."""
        return np.stack([_rotation(self.axis, np.radians(a)) for a in self.turns_deg])

    def copies(self, points: np.ndarray) -> np.ndarray:
        """``(..., 3)`` points (mm) -> ``(..., S, 3)`` their images under each turn, in order."""
        centred = np.asarray(points, dtype=np.float64) - self.centre
        return np.einsum("sij,...j->...si", self.rotations(), centred) + self.centre


def _unit(features: np.ndarray) -> np.ndarray:
    return features / np.maximum(np.linalg.norm(features, axis=1, keepdims=True), 1e-12)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(axis, dtype=np.float64) * angle)[0]


def symmetry_axis(
    points: np.ndarray,
    features: np.ndarray,
    far: float = 0.3,
    keep: float = 0.5,
    searched: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The axis that the cloud's feature twins are rotated about (steps 1 and 2).

    Args:
        points: ``(N, 3)`` cloud points (mm); features: ``(N, F)`` theirs.
        far: least twin distance, a fraction of the cloud's largest extent.
        keep: fraction of the pairs kept.
        searched: ``(Q,)`` indices of the points whose twins are sought (all when None).

    Returns:
        ``(3,)`` unit axis, ``(3,)`` its point nearest the origin, and ``(3,)`` the singular
        values of the unit chords (a small last one: the chords share a perpendicular axis).
    """
    points = np.asarray(points, dtype=np.float64)
    unit = _unit(np.asarray(features, dtype=np.float64))
    searched = np.arange(len(points)) if searched is None else np.asarray(searched)
    query = points[searched]
    cosine = unit[searched] @ unit.T
    extent = np.ptp(points, axis=0).max()
    cosine[np.linalg.norm(query[:, None] - points[None], axis=-1) < far * extent] = -np.inf
    twin = cosine.argmax(axis=1)
    best = cosine[np.arange(len(query)), twin]
    chosen = best >= np.quantile(best, 1.0 - keep)
    a, b = query[chosen], points[twin[chosen]]
    chords = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    _, singular, vt = np.linalg.svd(chords, full_matrices=False)
    axis = vt[-1] / np.linalg.norm(vt[-1])
    on_planes, *_ = np.linalg.lstsq(chords, (chords * (a + b) / 2).sum(axis=1), rcond=None)
    return axis, on_planes - axis * (on_planes @ axis), singular


def chance_agreement(
    points: np.ndarray, unit: np.ndarray, searched: np.ndarray, search: SymmetrySearch
) -> float:
    """The fraction of random pairs of points at least ``far`` apart whose features agree.

    Args:
        points: ``(N, 3)`` cloud points (mm); unit: ``(N, F)`` their unit features.
        searched: ``(Q,)`` indices of the points each paired with ``chance_pairs`` random
            partners (seeded: the same cloud gives the same level).
        search: the settings (``far``, ``agree``, ``chance_pairs``).

    Returns:
        The fraction in [0, 1] (0 when no pair is far enough apart).
    """
    partners = np.random.default_rng(0).integers(
        0, len(points), (len(searched), search.chance_pairs)
    )
    distance = np.linalg.norm(points[searched][:, None] - points[partners], axis=-1)
    far = distance >= search.far * np.ptp(points, axis=0).max()
    cosine = np.einsum("qf,qkf->qk", unit[searched], unit[partners])
    return float(np.count_nonzero(cosine[far] >= search.agree) / far.sum()) if far.any() else 0.0


def find_cloud_symmetry(
    points: np.ndarray, features: np.ndarray, search: SymmetrySearch | None = None
) -> CloudSymmetry:
    """The rotations about one axis that map the feature cloud onto itself (module docstring).

    Args:
        points: ``(N, 3)`` cloud points (object frame, mm), N >= 8.
        features: ``(N, F)`` their features.
        search: settings (`SymmetrySearch()` when None).

    Returns:
        `CloudSymmetry`; ``turns_deg == [0]`` when no symmetry was found.
    """
    search = search or SymmetrySearch()
    points = np.asarray(points, dtype=np.float64)
    features = np.asarray(features, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 8:
        raise ValueError(f"points must have shape (N >= 8, 3), got {points.shape}")
    if features.ndim != 2 or len(features) != len(points):
        raise ValueError(f"features must have shape ({len(points)}, F), got {features.shape}")
    every = np.linspace(0, len(points) - 1, min(len(points), search.max_points)).round()
    searched = every.astype(np.int64)
    axis, centre, singular = symmetry_axis(points, features, search.far, search.keep, searched)
    tree = cKDTree(points)
    reach = search.reach_spacings * float(np.median(tree.query(points[searched], k=2)[0][:, 1]))
    unit = _unit(features)
    chance = chance_agreement(points, unit, searched, search)
    angles = np.arange(0.0, 360.0, search.step_deg)
    scores = np.empty(len(angles))
    for i, angle in enumerate(angles):
        moved = (points[searched] - centre) @ _rotation(axis, np.radians(angle)).T + centre
        distance, nearest = tree.query(moved, distance_upper_bound=reach)
        landed = np.isfinite(distance)
        cosine = (unit[searched][landed] * unit[nearest[landed]]).sum(axis=1)
        scores[i] = np.count_nonzero(cosine >= search.agree) / len(searched)
    scores = (scores - chance) / (1.0 - chance) if chance < 1.0 else np.zeros_like(scores)
    accepted = scores >= search.accept
    accepted[0] = True
    continuous = bool(accepted.all())
    if continuous:
        turns = np.linspace(0.0, 360.0, search.orbit, endpoint=False)
    else:
        turns = np.array([0.0] + [angles[i] for i in _run_peaks(scores, accepted) if i != 0])
    return CloudSymmetry(axis, centre, angles, scores, chance, continuous, turns, singular)


def _run_peaks(scores: np.ndarray, accepted: np.ndarray) -> list[int]:
    """The best-scoring index of each circular run of accepted angles (the identity's run gives
    index 0)."""
    count, peaks = len(scores), []
    start = int(np.argmin(accepted))  # a rejected angle: runs never wrap past it
    run: list[int] = []
    for step in range(1, count + 1):
        i = (start + step) % count
        if accepted[i]:
            run.append(i)
        elif run:
            peaks.append(0 if 0 in run else max(run, key=lambda j: scores[j]))
            run = []
    return peaks
