"""Random clutter backgrounds and flat occluders that hide a chosen share of the object.

A background is low-frequency colour noise (a few random values upsampled with bicubic
interpolation) with random rectangles, circles and lines drawn on top. An occluder is a flat,
textured, star-shaped polygon or ellipse at constant depth in front of the object. Because the
shape is star-shaped about its centre, scaling it about that centre only ever grows it, so the
hidden fraction of the object grows monotonically with the scale and bisection finds a scale that
leaves the requested visible fraction.

Example:
    >>> import numpy as np
    >>> background = random_background(np.random.default_rng(0), 64, 48)
    >>> background.shape, bool(background.min() >= 0.0), bool(background.max() <= 1.0)
    ((48, 64, 3), True, True)
"""

from dataclasses import dataclass

import cv2
import numpy as np

# Occluders stand this far (mm) in front of the nearest visible object point.
OCCLUDER_MARGIN_MM = 20.0
# Bisection steps on the occluder scale before trying another occluder.
_BISECTION_STEPS = 30
_OCCLUDER_TRIES = 20


@dataclass
class Occluder:
    """A flat occluder facing the camera.

    Attributes:
        mask: Pixels it covers, shape ``(H, W)``, bool.
        rgb: Its colour, shape ``(H, W, 3)``, float64 in [0, 1] (meaningful on ``mask``).
        depth_mm: Its constant camera depth, in mm.
    """

    mask: np.ndarray
    rgb: np.ndarray
    depth_mm: float


def _random_colour(rng: np.random.Generator) -> tuple[float, float, float]:
    return tuple(float(c) for c in rng.uniform(0.0, 1.0, size=3))


def random_background(
    rng: np.random.Generator, width: int, height: int, n_shapes: int = 12
) -> np.ndarray:
    """Low-frequency colour noise with random rectangles, circles and lines.

    Args:
        rng: Random generator.
        width: Image width in pixels.
        height: Image height in pixels.
        n_shapes: Number of shapes drawn over the noise.

    Returns:
        Background colour, shape ``(height, width, 3)``, float64 in [0, 1].
    """
    if width < 2 or height < 2:
        raise ValueError(f"image size must be at least 2x2, got {width}x{height}")
    cells = rng.integers(2, 7, size=2)
    noise = rng.uniform(0.0, 1.0, size=(cells[0], cells[1], 3)).astype(np.float32)
    image = cv2.resize(noise, (width, height), interpolation=cv2.INTER_CUBIC)
    size = max(width, height)
    for _ in range(n_shapes):
        kind = rng.integers(3)
        colour = _random_colour(rng)
        x, y = int(rng.integers(width)), int(rng.integers(height))
        if kind == 0:
            w, h = (int(s) for s in rng.integers(2, size // 3 + 3, size=2))
            cv2.rectangle(image, (x, y), (x + w, y + h), colour, thickness=-1)
        elif kind == 1:
            radius = int(rng.integers(2, size // 6 + 3))
            cv2.circle(image, (x, y), radius, colour, thickness=-1, lineType=cv2.LINE_AA)
        else:
            x2, y2 = int(rng.integers(width)), int(rng.integers(height))
            thickness = int(rng.integers(1, max(2, size // 40) + 1))
            cv2.line(image, (x, y), (x2, y2), colour, thickness=thickness, lineType=cv2.LINE_AA)
    return np.clip(image, 0.0, 1.0).astype(np.float64)


def _unit_shape(rng: np.random.Generator) -> np.ndarray:
    """Outline ``(P, 2)`` of a random star-shaped polygon or ellipse of radius <= 1 about 0."""
    if rng.random() < 0.5:
        n = int(rng.integers(5, 10))
        angles = np.sort(rng.uniform(0.0, 2 * np.pi, size=n))
        radii = rng.uniform(0.5, 1.0, size=n)
    else:
        n = 48
        angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        a, b = 1.0, rng.uniform(0.4, 1.0)
        tilt = rng.uniform(0.0, np.pi)
        radii = a * b / np.hypot(b * np.cos(angles - tilt), a * np.sin(angles - tilt))
    return np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)


def _rasterise(outline: np.ndarray, centre: np.ndarray, scale: float, shape: tuple) -> np.ndarray:
    """Filled mask of ``centre + scale * outline`` in an image of ``shape (H, W)``."""
    mask = np.zeros(shape, dtype=np.uint8)
    # cv2 fixed point with 4 fractional bits: sub-pixel vertices at integer pixel centres.
    points = np.round((centre + scale * outline) * 16).astype(np.int32)
    cv2.fillPoly(mask, [points], 1, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def place_occluder(
    rng: np.random.Generator,
    object_mask: np.ndarray,
    object_depth: np.ndarray,
    visible_range: tuple[float, float] = (0.5, 0.7),
) -> Occluder:
    """Place a flat occluder so the object's visible fraction lands inside ``visible_range``.

    The centre is a random object pixel; the scale is bisected until the fraction of object
    pixels left uncovered lies inside the range.

    Args:
        rng: Random generator.
        object_mask: Full object silhouette, shape ``(H, W)``, bool, non-empty.
        object_depth: Object depth, shape ``(H, W)``, in mm (read on the mask).
        visible_range: Accepted range of the visible fraction, ``0 < low < high < 1``.

    Returns:
        The ``Occluder``, at ``OCCLUDER_MARGIN_MM`` in front of the object's nearest point.

    Raises:
        RuntimeError: If no tried occluder reaches the range (object too small in pixels).
    """
    object_mask = np.asarray(object_mask, dtype=bool)
    if object_mask.ndim != 2 or not object_mask.any():
        raise ValueError("object_mask must be a non-empty (H, W) mask")
    if object_depth.shape != object_mask.shape:
        raise ValueError(f"object_depth {object_depth.shape} must match mask {object_mask.shape}")
    low, high = visible_range
    if not 0.0 < low < high < 1.0:
        raise ValueError(f"visible_range must satisfy 0 < low < high < 1, got {visible_range}")

    height, width = object_mask.shape
    rows, cols = np.nonzero(object_mask)
    total = len(rows)
    for _ in range(_OCCLUDER_TRIES):
        pick = rng.integers(total)
        centre = np.array([cols[pick], rows[pick]], dtype=np.float64)
        outline = _unit_shape(rng)
        small, large = 0.0, float(np.hypot(width, height))
        for _ in range(_BISECTION_STEPS):
            scale = 0.5 * (small + large)
            cover = _rasterise(outline, centre, scale, (height, width))
            visible = np.count_nonzero(object_mask & ~cover) / total
            if low <= visible <= high:
                depth = max(float(object_depth[object_mask].min()) - OCCLUDER_MARGIN_MM, 1.0)
                texture = random_background(rng, width, height, n_shapes=4)
                return Occluder(mask=cover, rgb=texture, depth_mm=depth)
            if visible > high:
                small = scale
            else:
                large = scale
    raise RuntimeError(
        f"could not hide {1 - high:.0%}-{1 - low:.0%} of a {total}-pixel object with an occluder"
    )
