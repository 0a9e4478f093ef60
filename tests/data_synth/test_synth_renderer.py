import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_synth import make_object
from data_synth.renderer import DEFAULT_AMBIENT, render
from data_synth.views import intrinsics, sample_pose

WIDTH, HEIGHT = 96, 72
HALF_EXTENTS = np.array([45.0, 30.0, 20.0])  # the brick


def _pose(rotation: np.ndarray, translation) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = translation
    return pose


def _pixel_rays(K: np.ndarray) -> np.ndarray:
    us, vs = np.meshgrid(np.arange(WIDTH), np.arange(HEIGHT))
    pixels = np.stack([us, vs, np.ones_like(us)], axis=-1).astype(float)
    return pixels @ np.linalg.inv(K).T  # (H, W, 3), z = 1


def _slab_depth(K: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Closed-form camera depth of an axis-aligned box (slab method); inf where rays miss."""
    rotation, translation = pose[:3, :3], pose[:3, 3]
    origin = -rotation.T @ translation
    directions = _pixel_rays(K) @ rotation  # object frame, camera z = 1
    with np.errstate(divide="ignore", invalid="ignore"):
        near = (-HALF_EXTENTS - origin) / directions
        far = (HALF_EXTENTS - origin) / directions
    t_near = np.minimum(near, far).max(axis=-1)
    t_far = np.maximum(near, far).min(axis=-1)
    return np.where((t_near <= t_far) & (t_far > 0), t_near, np.inf)


def test_frontal_box_face_depth_and_headlight_shading():
    K = intrinsics(WIDTH, HEIGHT)
    brick = make_object("brick")
    view = render(brick, K, _pose(np.eye(3), [5.0, -3.0, 350.0]), WIDTH, HEIGHT)
    assert view.mask.sum() > 500
    # Only the face z = -20 is visible: depth = t_z - half size everywhere on the mask.
    np.testing.assert_allclose(view.depth[view.mask], 330.0, atol=1e-9)
    assert np.all(view.depth[~view.mask] == 0) and np.all(view.rgb[~view.mask] == 0)
    # |n . w| = 1 / |K^-1 [u, v, 1]| for the face normal (0, 0, -1).
    cos = 1.0 / np.linalg.norm(_pixel_rays(K), axis=-1)
    expected = brick.albedo_fn(np.zeros((1, 3)))[0] * (
        DEFAULT_AMBIENT + (1 - DEFAULT_AMBIENT) * cos[..., None]
    )
    np.testing.assert_allclose(view.rgb[view.mask], expected[view.mask], atol=1e-9)


def test_tilted_box_matches_the_closed_form_ray_box_intersection():
    K = intrinsics(WIDTH, HEIGHT)
    rotation = Rotation.from_euler("xyz", [35, -50, 20], degrees=True).as_matrix()
    pose = _pose(rotation, [-8.0, 6.0, 450.0])
    view = render(make_object("brick"), K, pose, WIDTH, HEIGHT)
    expected = _slab_depth(K, pose)
    hit = np.isfinite(expected)
    both = hit & view.mask
    # Silhouettes may differ only on pixels whose centre sits on an edge.
    assert np.count_nonzero(hit ^ view.mask) <= 3
    assert both.sum() > 500
    np.testing.assert_allclose(view.depth[both], expected[both], atol=1e-6)


@pytest.mark.parametrize("name", ["gadget", "brick", "ring"])
def test_silhouette_agrees_with_projected_vertices(name):
    obj = make_object(name)
    K = intrinsics(WIDTH, HEIGHT)
    rng = np.random.default_rng(7)
    for _ in range(3):
        pose = sample_pose(rng, K, WIDTH, HEIGHT, obj.radius_mm, obj.diameter_mm)
        view = render(obj, K, pose, WIDTH, HEIGHT)
        rvec, _ = cv2.Rodrigues(pose[:3, :3])
        pixels, _ = cv2.projectPoints(obj.mesh.vertices, rvec, pose[:3, 3], K, None)
        pixels = pixels.reshape(-1, 2)
        rows, cols = np.nonzero(view.mask)
        rendered_box = np.array([cols.min(), rows.min(), cols.max(), rows.max()])
        projected_box = np.concatenate([pixels.min(axis=0), pixels.max(axis=0)])
        # Pixel centres on the mask lie inside the projected hull, and reach to within 1.5 px of
        # its extremes (a thin spike at an extreme vertex can fall between pixel centres).
        assert np.all(rendered_box[:2] >= projected_box[:2] - 1e-6)
        assert np.all(rendered_box[2:] <= projected_box[2:] + 1e-6)
        np.testing.assert_allclose(rendered_box, projected_box, atol=1.5)
        # The filled hull of the projected vertices matches the hull of the rendered mask.
        hull = cv2.convexHull(pixels.astype(np.float32))
        projected = np.zeros((HEIGHT, WIDTH), np.uint8)
        cv2.fillConvexPoly(projected, np.round(hull * 16).astype(np.int32), 1, shift=4)
        mask_hull = cv2.convexHull(np.stack([cols, rows], axis=1).astype(np.int32))
        rendered = np.zeros((HEIGHT, WIDTH), np.uint8)
        cv2.fillConvexPoly(rendered, mask_hull, 1)
        intersection = np.count_nonzero(projected & rendered)
        union = np.count_nonzero(projected | rendered)
        assert intersection / union > 0.9


def test_ring_hole_shows_through():
    K = intrinsics(WIDTH, HEIGHT)
    view = render(make_object("ring"), K, _pose(np.eye(3), [0.0, 0.0, 600.0]), WIDTH, HEIGHT)
    u, v = np.round(K[:2, 2]).astype(int)
    assert not view.mask[v, u]  # looking down the axis through the hole
    offset = int(round(K[0, 0] * 42.0 / 585.0))  # a point on the top face, r = 42 mm
    assert view.mask[v, u + offset]
    np.testing.assert_allclose(view.depth[v, u + offset], 585.0, atol=1e-6)


def test_object_behind_the_camera_renders_nothing():
    K = intrinsics(WIDTH, HEIGHT)
    view = render(make_object("brick"), K, _pose(np.eye(3), [0, 0, -500.0]), WIDTH, HEIGHT)
    assert not view.mask.any() and not view.depth.any()


def test_bad_inputs_are_rejected():
    obj = make_object("brick")
    K = intrinsics(WIDTH, HEIGHT)
    with pytest.raises(ValueError, match="K must have shape"):
        render(obj, K[:2], np.eye(4), WIDTH, HEIGHT)
    with pytest.raises(ValueError, match="pose must have shape"):
        render(obj, K, np.eye(3), WIDTH, HEIGHT)
    with pytest.raises(ValueError, match="ambient"):
        render(obj, K, np.eye(4), WIDTH, HEIGHT, ambient=1.5)
