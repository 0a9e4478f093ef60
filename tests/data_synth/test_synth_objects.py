import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from data_synth import OBJECT_NAMES, make_object
from data_synth.objects import albedo, diameter


def _transform(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ transform[:3, :3].T + transform[:3, 3]


def _max_nearest_distance(points: np.ndarray, moved: np.ndarray) -> float:
    return float(cKDTree(points).query(moved)[0].max())


def test_ids_and_names():
    assert [make_object(name).obj_id for name in OBJECT_NAMES] == [1, 2, 3]
    assert [make_object(name).name for name in OBJECT_NAMES] == list(OBJECT_NAMES)


def test_unknown_object_is_rejected():
    with pytest.raises(ValueError, match="unknown object 'teapot'"):
        make_object("teapot")


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_objects_are_centred_and_tiny(name):
    obj = make_object(name)
    np.testing.assert_allclose(obj.mesh.bounds.mean(axis=0), 0.0, atol=1e-9)
    assert 100.0 <= obj.diameter_mm <= 130.0
    assert obj.diameter_mm <= 2 * obj.radius_mm + 1e-9


def test_brick_diameter_is_its_space_diagonal():
    assert make_object("brick").diameter_mm == pytest.approx(np.sqrt(90**2 + 60**2 + 40**2))


def test_ring_diameter_spans_outer_rim_and_height():
    # 64 sections include antipodal rim vertices, so the hull diameter is exact.
    assert make_object("ring").diameter_mm == pytest.approx(np.hypot(110.0, 30.0))


def test_diameter_is_the_largest_hull_vertex_distance():
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3], [0.1, 0.1, 0.1]], float)
    assert diameter(corners) == pytest.approx(np.hypot(2.0, 3.0))


@pytest.mark.parametrize("name", ["brick", "ring"])
def test_discrete_symmetries_map_the_mesh_onto_itself(name):
    obj = make_object(name)
    vertices = obj.mesh.vertices
    assert obj.symmetries_discrete
    for symmetry in obj.symmetries_discrete:
        assert symmetry.shape == (4, 4)
        assert not np.allclose(symmetry, np.eye(4))
        assert np.linalg.det(symmetry[:3, :3]) == pytest.approx(1.0)  # a rotation, not a mirror
        assert _max_nearest_distance(vertices, _transform(symmetry, vertices)) < 1e-6


def test_brick_is_not_symmetric_under_a_quarter_turn():
    vertices = make_object("brick").mesh.vertices
    quarter = np.eye(4)
    quarter[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    assert _max_nearest_distance(vertices, _transform(quarter, vertices)) > 10.0


def test_ring_turns_onto_itself_about_its_axis():
    obj = make_object("ring")
    (symmetry,) = obj.symmetries_continuous
    np.testing.assert_allclose(symmetry["axis"], [0, 0, 1])
    np.testing.assert_allclose(symmetry["offset"], [0, 0, 0])
    vertices = obj.mesh.vertices
    step = Rotation.from_euler("z", 3 * 360 / 64, degrees=True).as_matrix()
    assert _max_nearest_distance(vertices, vertices @ step.T) < 1e-6
    radii = np.hypot(vertices[:, 0], vertices[:, 1])
    assert set(np.round(radii, 6)) == {30.0, 55.0}


def test_gadget_has_no_symmetry():
    obj = make_object("gadget")
    assert obj.symmetries_discrete == [] and obj.symmetries_continuous == []
    vertices = obj.mesh.vertices
    for axis in "xyz":
        flip = np.eye(4)
        flip[:3, :3] = Rotation.from_euler(axis, 180, degrees=True).as_matrix()
        assert _max_nearest_distance(vertices, _transform(flip, vertices)) > 5.0


def test_albedo_is_in_range_varied_and_smooth():
    points = np.random.default_rng(0).uniform(-60, 60, size=(5000, 3))
    colours = albedo(points)
    assert colours.shape == (5000, 3)
    assert colours.min() >= 0.0 and colours.max() <= 1.0
    assert np.all(colours.std(axis=0) > 0.1)
    step = albedo(points + np.array([0.5, 0.0, 0.0]))
    assert np.abs(step - colours).max() < 0.1
    assert np.abs(step - colours).max() > 1e-3


def test_untextured_objects_have_uniform_albedo():
    points = np.random.default_rng(1).uniform(-60, 60, size=(100, 3))
    for name in ("brick", "ring"):
        colours = make_object(name).albedo_fn(points)
        assert colours.shape == (100, 3)
        assert np.ptp(colours, axis=0).max() == 0.0


def test_albedo_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        albedo(np.zeros((4, 2)))


def test_shading_normals_keep_box_creases_and_smooth_the_ring_wall():
    brick = make_object("brick").mesh
    # Every vertex normal of a creased box is one of the six face directions.
    assert np.allclose(np.abs(brick.vertex_normals).max(axis=1), 1.0)
    ring = make_object("ring").mesh
    on_outer_wall = np.isclose(np.hypot(*ring.vertices[:, :2].T), 55.0)
    horizontal = np.abs(ring.vertex_normals[:, 2]) < 1e-9
    radial = ring.vertices[:, :2] / np.linalg.norm(ring.vertices[:, :2], axis=1, keepdims=True)
    # Wall vertices (split from the cap ones) carry radial normals, not face normals.
    wall = on_outer_wall & horizontal
    assert wall.sum() == 2 * 64
    np.testing.assert_allclose(ring.vertex_normals[wall, :2], radial[wall], atol=1e-9)
