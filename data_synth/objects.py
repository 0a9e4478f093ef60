"""Three procedural tiny objects: a textured asymmetric gadget and two texture-less symmetric ones.

All meshes are in millimetres, centred at the origin (the centre of their axis-aligned bounding
box) and about 100-130 mm across. Symmetries follow the BOP convention: a discrete symmetry is a
4x4 transform ``S`` (translation in mm) with ``mesh == S(mesh)``; a continuous symmetry is a
rotation axis through ``offset`` (mm) about which every angle maps the mesh onto itself.

Example:
    >>> obj = make_object("brick")
    >>> obj.obj_id, len(obj.symmetries_discrete)
    (2, 3)
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.distance import pdist

OBJECT_NAMES = ("gadget", "brick", "ring")

# Faces meeting at more than this angle keep a crease in the shading normals.
_CREASE_ANGLE = np.radians(30.0)

# Gadget texture: per-channel sums of sines with fixed wave vectors (rad/mm, periods 25-45 mm),
# plus one set of soft stripes (period ~21 mm). Amplitudes per channel sum to 0.42, so the
# albedo stays inside [0.08, 0.92] by construction.
_WAVE_VECTORS = np.array(
    [
        [0.13, 0.06, -0.08],
        [-0.05, 0.16, 0.07],
        [0.07, -0.10, 0.15],
        [0.19, 0.11, 0.03],
    ]
)
_WAVE_AMPLITUDES = np.array(
    [
        [0.14, 0.05, 0.10],
        [0.06, 0.13, 0.04],
        [0.05, 0.08, 0.14],
        [0.07, 0.06, 0.04],
    ]
)
_WAVE_PHASES = np.array(
    [
        [0.0, 1.3, 2.6],
        [0.7, 2.1, 4.0],
        [1.9, 3.4, 0.4],
        [2.8, 0.2, 5.1],
    ]
)
_STRIPE_VECTOR = np.array([0.21, -0.17, 0.12])
_STRIPE_AMPLITUDES = np.array([0.10, -0.10, 0.10])
_STRIPE_SHARPNESS = 3.0

_BRICK_EXTENTS_MM = (90.0, 60.0, 40.0)
_BRICK_ALBEDO = (0.80, 0.52, 0.30)
_RING_RADII_MM = (30.0, 55.0)
_RING_HEIGHT_MM = 30.0
_RING_SECTIONS = 64
_RING_ALBEDO = (0.45, 0.62, 0.82)
# Edge length (mm) the gadget is subdivided to, so its PLY vertex colours resolve the texture.
_GADGET_MAX_EDGE_MM = 4.0


AlbedoFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class SynthObject:
    """A procedural object with its appearance and symmetries.

    Attributes:
        name: One of ``OBJECT_NAMES``.
        obj_id: BOP object id (1-based).
        mesh: Triangle mesh in mm, centred at the origin. Vertices are split at creases so
            ``mesh.vertex_normals`` are smooth shading normals.
        albedo_fn: Maps object-frame points ``(N, 3)`` in mm to colours ``(N, 3)`` in [0, 1].
        symmetries_discrete: Non-identity 4x4 symmetry transforms (translation in mm).
        symmetries_continuous: Dicts ``{"axis": (3,), "offset": (3,) mm}``.
    """

    name: str
    obj_id: int
    mesh: trimesh.Trimesh
    albedo_fn: AlbedoFn
    symmetries_discrete: list[np.ndarray] = field(default_factory=list)
    symmetries_continuous: list[dict] = field(default_factory=list)

    @cached_property
    def diameter_mm(self) -> float:
        """BOP diameter of the mesh, in mm (see ``diameter``)."""
        return diameter(self.mesh.vertices)

    @cached_property
    def radius_mm(self) -> float:
        """Radius of the smallest origin-centred sphere containing the mesh, in mm."""
        return float(np.linalg.norm(self.mesh.vertices, axis=1).max())


def _check_points(points_mm: np.ndarray) -> np.ndarray:
    points = np.asarray(points_mm, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points_mm must have shape (N, 3), got {points.shape}")
    return points


def albedo(points_mm: np.ndarray) -> np.ndarray:
    """Solid texture of the gadget, a smooth function of the object-frame point.

    ``c_k(p) = 0.5 + sum_j A_jk sin(w_j . p + phi_jk) + B_k tanh(s sin(v . p))``, with four fixed
    wave vectors ``w_j`` and one soft stripe direction ``v``.

    Args:
        points_mm: Object-frame points, shape ``(N, 3)``, in mm.

    Returns:
        RGB albedo, shape ``(N, 3)``, float64 in [0, 1].
    """
    points = _check_points(points_mm)
    phases = points @ _WAVE_VECTORS.T  # (N, 4)
    waves = np.sin(phases[:, :, None] + _WAVE_PHASES[None]) * _WAVE_AMPLITUDES[None]
    stripes = np.tanh(_STRIPE_SHARPNESS * np.sin(points @ _STRIPE_VECTOR))
    return 0.5 + waves.sum(axis=1) + stripes[:, None] * _STRIPE_AMPLITUDES[None]


def _uniform_albedo(rgb: tuple[float, float, float]) -> AlbedoFn:
    colour = np.asarray(rgb, dtype=np.float64)

    def albedo_fn(points_mm: np.ndarray) -> np.ndarray:
        points = _check_points(points_mm)
        return np.broadcast_to(colour, (len(points), 3)).copy()

    return albedo_fn


def _rotation_180(axis: int) -> np.ndarray:
    transform = np.diag([-1.0, -1.0, -1.0, 1.0])
    transform[axis, axis] = 1.0
    return transform


def _centred(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def _make_gadget() -> SynthObject:
    body = trimesh.creation.box(extents=(76.0, 50.0, 38.0))
    chimney = trimesh.creation.cylinder(radius=13.0, height=34.0, sections=32)
    chimney.apply_translation((20.0, 6.0, 32.0))
    knob = trimesh.creation.icosphere(subdivisions=3, radius=13.0)
    knob.apply_translation((-44.0, -10.0, -6.0))
    parts = trimesh.util.concatenate([body, chimney, knob])
    vertices, faces = trimesh.remesh.subdivide_to_size(
        parts.vertices, parts.faces, max_edge=_GADGET_MAX_EDGE_MM
    )
    mesh = _centred(trimesh.Trimesh(vertices, faces))
    return SynthObject(
        name="gadget",
        obj_id=1,
        mesh=trimesh.graph.smooth_shade(mesh, angle=_CREASE_ANGLE),
        albedo_fn=albedo,
    )


def _make_brick() -> SynthObject:
    mesh = trimesh.creation.box(extents=_BRICK_EXTENTS_MM)
    return SynthObject(
        name="brick",
        obj_id=2,
        mesh=trimesh.graph.smooth_shade(mesh, angle=_CREASE_ANGLE),
        albedo_fn=_uniform_albedo(_BRICK_ALBEDO),
        symmetries_discrete=[_rotation_180(axis) for axis in range(3)],
    )


def _make_ring() -> SynthObject:
    r_min, r_max = _RING_RADII_MM
    mesh = trimesh.creation.annulus(
        r_min=r_min, r_max=r_max, height=_RING_HEIGHT_MM, sections=_RING_SECTIONS
    )
    return SynthObject(
        name="ring",
        obj_id=3,
        mesh=trimesh.graph.smooth_shade(_centred(mesh), angle=_CREASE_ANGLE),
        albedo_fn=_uniform_albedo(_RING_ALBEDO),
        symmetries_discrete=[_rotation_180(0)],
        symmetries_continuous=[{"axis": [0.0, 0.0, 1.0], "offset": [0.0, 0.0, 0.0]}],
    )


_FACTORIES = {"gadget": _make_gadget, "brick": _make_brick, "ring": _make_ring}


def make_object(name: str) -> SynthObject:
    """Build one of the procedural objects.

    Args:
        name: One of ``OBJECT_NAMES``.

    Returns:
        A fresh ``SynthObject``.

    Raises:
        ValueError: If ``name`` is unknown.
    """
    if name not in _FACTORIES:
        raise ValueError(f"unknown object {name!r}; choose from {', '.join(OBJECT_NAMES)}")
    return _FACTORIES[name]()


def diameter(vertices_mm: np.ndarray) -> float:
    """Object diameter as in BOP: the largest distance between two convex-hull vertices.

    Args:
        vertices_mm: Mesh vertices, shape ``(V, 3)``, in mm.

    Returns:
        Diameter in mm.
    """
    points = _check_points(vertices_mm)
    hull = ConvexHull(points)
    return float(pdist(points[hull.vertices]).max())
