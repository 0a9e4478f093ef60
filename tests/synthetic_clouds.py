"""Synthetic feature clouds shared by the symmetry tests (not a test module)."""

import numpy as np

BOX_HALF_EXTENTS_MM = (45.0, 30.0, 20.0)


def smooth_features(coordinates: np.ndarray, seed: int = 0) -> np.ndarray:
    """``(N, C)`` -> ``(N, 12)`` smooth random features of the given per-point coordinates."""
    rng = np.random.default_rng(seed)
    weights = rng.normal(0.0, 1.0, (coordinates.shape[1], 12))
    return np.cos(coordinates @ weights + rng.uniform(0, 2 * np.pi, 12))


def box_surface(spacing_mm: float = 3.0) -> np.ndarray:
    """``(N, 3)`` surface points of a 90 x 60 x 40 mm box centred at the origin, on a grid of
    about ``spacing_mm``."""
    half = np.array(BOX_HALF_EXTENTS_MM)
    points = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        u, v = np.meshgrid(
            *(np.arange(-half[a], half[a] + 0.1, spacing_mm) for a in others), indexing="ij"
        )
        for sign in (-1.0, 1.0):
            face = np.zeros((u.size, 3))
            face[:, others[0]], face[:, others[1]] = u.ravel(), v.ravel()
            face[:, axis] = sign * half[axis]
            points.append(face)
    return np.unique(np.concatenate(points).round(6), axis=0)


def half_turn_features(points: np.ndarray) -> np.ndarray:
    """``(N, 12)`` features of functions of x^2, y^2, xy and z: unchanged by the half turn about
    z, changed by every other rotation about z of the box (x^2 and y^2 swap under a quarter
    turn)."""
    x, y, z = np.asarray(points, dtype=np.float64).T
    return smooth_features(np.stack([x * x / 1000, y * y / 1000, x * y / 1000, z / 20], axis=1))
