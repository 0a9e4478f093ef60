"""Camera intrinsics and random object-to-camera poses on the upper view hemisphere.

Conventions: OpenCV camera (x right, y down, z forward), pixel centres at integer coordinates,
poses are 4x4 object-to-camera transforms ``T = [R | t]`` with ``t`` in mm, so a point ``p`` of
the object projects to ``K (R p + t)``.

A pose is drawn as: a camera centre at distance ``d`` from the object origin (azimuth uniform,
elevation uniform above the object's xy plane), looking at the origin, rolled about its optical
axis, then turned so the origin appears at a random target pixel instead of the principal point.
The camera centre stays where it was drawn, so the elevation range holds exactly.

Example:
    >>> import numpy as np
    >>> K = intrinsics(160, 120)
    >>> rng = np.random.default_rng(0)
    >>> pose = sample_pose(rng, K, 160, 120, radius_mm=60.0, diameter_mm=110.0)
    >>> pose.shape
    (4, 4)
"""

import numpy as np
from scipy.spatial.transform import Rotation

# Focal length as a multiple of the image width (a ~40 degree horizontal field of view).
_FOCAL_PER_WIDTH = 1.4
# Principal point offset from the image centre, as fractions of width and height.
_PRINCIPAL_OFFSET = (0.021, -0.017)


def intrinsics(width: int, height: int) -> np.ndarray:
    """Pinhole intrinsics with ``fx = fy = 1.4 width`` and a slightly off-centre principal point.

    Args:
        width: Image width in pixels.
        height: Image height in pixels.

    Returns:
        ``K``, shape ``(3, 3)``, float64, in pixels.
    """
    if width < 1 or height < 1:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    focal = _FOCAL_PER_WIDTH * width
    cx = (width - 1) / 2 + _PRINCIPAL_OFFSET[0] * width
    cy = (height - 1) / 2 + _PRINCIPAL_OFFSET[1] * height
    return np.array([[focal, 0.0, cx], [0.0, focal, cy], [0.0, 0.0, 1.0]])


def look_at(camera_centre: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation of a camera at ``camera_centre`` (object frame, mm) looking at the origin.

    The image y axis points along ``-up`` as far as possible (y down in OpenCV).

    Args:
        camera_centre: Camera centre in the object frame, shape ``(3,)``; not parallel to ``up``.
        up: World up direction in the object frame, shape ``(3,)``.

    Returns:
        ``R_m2c``, shape ``(3, 3)``: its rows are the camera axes in object coordinates.
    """
    forward = -np.asarray(camera_centre, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    norm = np.linalg.norm(right)
    if norm < 1e-9:
        raise ValueError("camera_centre is parallel to up; the roll is undefined")
    right /= norm
    down = np.cross(forward, right)
    return np.stack([right, down, forward])


def _rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """Smallest rotation taking the optical axis ``(0, 0, 1)`` onto the unit ``direction``."""
    axis = np.cross([0.0, 0.0, 1.0], direction)
    sin_angle = np.linalg.norm(axis)
    if sin_angle < 1e-12:
        return np.eye(3)
    angle = np.arctan2(sin_angle, direction[2])
    return Rotation.from_rotvec(axis / sin_angle * angle).as_matrix()


def _frustum_normals(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """Inward unit normals ``(4, 3)`` of the planes through the camera centre and image borders.

    The image spans pixel coordinates ``[-0.5, width - 0.5] x [-0.5, height - 0.5]``.
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    normals = np.array(
        [
            [fx, 0.0, cx + 0.5],
            [-fx, 0.0, width - 0.5 - cx],
            [0.0, fy, cy + 0.5],
            [0.0, -fy, height - 0.5 - cy],
        ]
    )
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def sample_pose(
    rng: np.random.Generator,
    K: np.ndarray,
    width: int,
    height: int,
    radius_mm: float,
    diameter_mm: float,
    coverage: tuple[float, float] = (0.35, 0.6),
    elevation_deg: tuple[float, float] = (10.0, 80.0),
    max_tries: int = 1000,
) -> np.ndarray:
    """Draw a random object-to-camera pose whose bounding sphere is fully inside the image.

    The distance is ``d = fy D / (f h)`` with ``f ~ U(coverage)``, so an object of diameter ``D``
    spans at most about a fraction ``f`` of the image height ``h``. The object origin lands at a
    uniformly drawn pixel ``(u, v)``, i.e. ``t = z K^-1 [u, v, 1]``; pixels are redrawn until the
    bounding sphere of radius ``r`` clears all four image borders.

    Args:
        rng: Random generator (the only source of randomness).
        K: Intrinsics, shape ``(3, 3)``.
        width: Image width in pixels.
        height: Image height in pixels.
        radius_mm: Radius of an origin-centred sphere containing the object, in mm.
        diameter_mm: Object diameter (largest extent), in mm; at most ``2 radius_mm``.
        coverage: Range of the object's projected diameter as a fraction of the image height.
        elevation_deg: Range of the camera elevation above the object's xy plane, in degrees.
        max_tries: Target pixels tried before giving up.

    Returns:
        Object-to-camera pose, shape ``(4, 4)``, float64, translation in mm.

    Raises:
        RuntimeError: If no target pixel keeps the sphere inside the image.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    if not 0 < diameter_mm <= 2 * radius_mm:
        raise ValueError(
            f"need 0 < diameter_mm <= 2 radius_mm, got diameter {diameter_mm}, radius {radius_mm}"
        )
    if not 0 < coverage[0] <= coverage[1] < 1:
        raise ValueError(f"coverage must satisfy 0 < low <= high < 1, got {coverage}")
    if not 0 <= elevation_deg[0] <= elevation_deg[1] < 90:
        raise ValueError(f"elevation_deg must lie in [0, 90), got {elevation_deg}")

    fraction = rng.uniform(*coverage)
    distance = K[1, 1] * diameter_mm / (fraction * height)
    azimuth = rng.uniform(-np.pi, np.pi)
    elevation = np.radians(rng.uniform(*elevation_deg))
    roll = rng.uniform(-np.pi, np.pi)
    centre = distance * np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    rotation = Rotation.from_euler("z", roll).as_matrix() @ look_at(centre)

    normals = _frustum_normals(K, width, height)
    K_inv = np.linalg.inv(K)
    for _ in range(max_tries):
        pixel = np.array([rng.uniform(-0.5, width - 0.5), rng.uniform(-0.5, height - 0.5), 1.0])
        ray = K_inv @ pixel
        ray /= np.linalg.norm(ray)
        translation = distance * ray
        if np.all(normals @ translation >= radius_mm):
            pose = np.eye(4)
            pose[:3, :3] = _rotation_z_to(ray) @ rotation
            pose[:3, 3] = translation
            return pose
    raise RuntimeError(
        f"no pose keeps a {radius_mm:.1f} mm sphere inside a {width}x{height} image "
        f"after {max_tries} tries"
    )
