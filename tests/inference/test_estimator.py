import dataclasses

import cv2
import numpy as np
import pytest
import torch
from synthetic_clouds import box_surface, half_turn_features

from nerffeat_lite.fields import GridField
from nerffeat_lite.fields.analytic import ConstantBox
from nerffeat_lite.fields.siren import SirenField
from nerffeat_lite.geometry.bounds import Bounds
from nerffeat_lite.geometry.crops import SquareCrop, crop_image, crop_mask
from nerffeat_lite.inference.config import (
    InferenceConfig,
    MatchingConfig,
    RematchConfig,
    SymmetryConfig,
)
from nerffeat_lite.inference.estimator import PoseEstimator
from nerffeat_lite.inference.mask_head import largest_component, uncrop_mask
from nerffeat_lite.inference.pnp import PnPConfig, solve_pnp
from nerffeat_lite.inference.prediction import PosePrediction
from nerffeat_lite.stage1.train import Stage1Config, Stage1Model
from nerffeat_lite.stage2.config import FeatureFieldConfig, Stage2Config, UNetConfig
from nerffeat_lite.stage2.evaluate import FeatureCloud
from nerffeat_lite.stage2.train import Stage2Model
from nerffeat_lite.stage2.unet import UNet


def _rotation(angle: float) -> torch.Tensor:
    c, s = np.cos(angle), np.sin(angle)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def _model(anchor: torch.Tensor, bounds: Bounds) -> Stage2Model:
    stage1 = Stage1Model(GridField(resolution=4), bounds, anchor, Stage1Config())
    config = Stage2Config(
        crop_size=16, unet=UNetConfig(widths=(4,)), feature_field=FeatureFieldConfig(width=8)
    )
    return Stage2Model(stage1, SirenField(12, 8), UNet(12, (4,)), config)


def test_cloud_is_transferred_exactly_into_the_object_frame():
    # Object points -> anchor camera frame (T_0) -> normalised frame (bounds); the estimator must
    # bring them back to the object frame, where PnP then yields object-to-camera poses.
    generator = torch.Generator().manual_seed(0)
    object_points = torch.rand(50, 3, generator=generator, dtype=torch.float64) * 80 - 40
    anchor = torch.eye(4, dtype=torch.float64)
    anchor[:3, :3] = _rotation(0.7) @ _rotation(0.2).T.roll(1, 0).roll(1, 1)
    anchor[:3, 3] = torch.tensor([10.0, -20.0, 400.0])
    anchor_points = object_points @ anchor[:3, :3].T + anchor[:3, 3]
    bounds = Bounds(centre=[12.0, -18.0, 398.0], half_extent=[45.0, 45.0, 45.0], scale=50.0)
    normalised = torch.as_tensor(bounds.to_normalised(anchor_points))
    cloud = FeatureCloud(points=normalised.float(), features=torch.randn(50, 12))
    estimator = PoseEstimator(_model(anchor, bounds), cloud)
    np.testing.assert_allclose(estimator.cloud_points, object_points.numpy(), atol=1e-3)


def test_no_mask_means_no_pose_not_an_error():
    bounds = Bounds(centre=[0.0, 0.0, 0.0], half_extent=[1.0, 1.0, 1.0], scale=1.0)
    cloud = FeatureCloud(points=torch.zeros(4, 3), features=torch.randn(4, 12))
    estimator = PoseEstimator(_model(torch.eye(4, dtype=torch.float64), bounds), cloud)
    rgb = np.zeros((12, 16, 3), dtype=np.uint8)
    K = np.array([[20.0, 0, 8], [0, 20.0, 6], [0, 0, 1]])
    prediction = estimator.predict(rgb, K, mask=np.zeros((12, 16), dtype=bool))
    assert not prediction.success and np.isnan(prediction.pose).all()
    assert prediction.seconds["total"] >= 0


def test_an_empty_cloud_means_no_pose_not_an_error():
    bounds = Bounds(centre=[0.0, 0.0, 0.0], half_extent=[1.0, 1.0, 1.0], scale=1.0)
    cloud = FeatureCloud(points=torch.zeros(0, 3), features=torch.zeros(0, 12))
    estimator = PoseEstimator(_model(torch.eye(4, dtype=torch.float64), bounds), cloud)
    rgb = np.zeros((12, 16, 3), dtype=np.uint8)
    mask = np.zeros((12, 16), dtype=bool)
    mask[3:9, 4:12] = True
    K = np.array([[20.0, 0, 8], [0, 20.0, 6], [0, 0, 1]])
    prediction = estimator.predict(rgb, K, mask=mask)
    assert not prediction.success and len(prediction.points) == 0


def test_bad_inputs_are_named():
    bounds = Bounds(centre=[0.0, 0.0, 0.0], half_extent=[1.0, 1.0, 1.0], scale=1.0)
    cloud = FeatureCloud(points=torch.zeros(4, 3), features=torch.randn(4, 12))
    estimator = PoseEstimator(_model(torch.eye(4, dtype=torch.float64), bounds), cloud)
    K = np.eye(3)
    with pytest.raises(ValueError, match="rgb"):
        estimator.predict(np.zeros((12, 16, 3)), K)
    with pytest.raises(ValueError, match="mask"):
        estimator.predict(np.zeros((12, 16, 3), dtype=np.uint8), K, mask=np.zeros((5, 5)))
    with pytest.raises(ValueError, match="keep_fraction"):
        MatchingConfig(keep_fraction=0.0)
    with pytest.raises(ValueError, match="max_matches"):
        MatchingConfig(max_matches=3)
    with pytest.raises(ValueError, match="mask_scale"):
        InferenceConfig(mask_scale=0.0)
    with pytest.raises(ValueError, match="mask_refinements"):
        InferenceConfig(mask_refinements=-1)
    with pytest.raises(ValueError, match="silhouette_range"):
        InferenceConfig(silhouette_range=1.0)
    with pytest.raises(ValueError, match="RematchConfig.pool"):
        RematchConfig(pool=-1)
    with pytest.raises(ValueError, match="RematchConfig.pixels"):
        RematchConfig(pixels=3)
    with pytest.raises(ValueError, match="thresholds_px"):
        RematchConfig(thresholds_px=(3.0, -1.0))
    with pytest.raises(ValueError, match="thresholds_px"):
        RematchConfig(thresholds_px=(float("inf"),))
    with pytest.raises(ValueError, match="SymmetryConfig.search must"):
        SymmetryConfig(search=True)
    for name, value in (("copies", 1), ("pnp_iterations", 0), ("rematch_pool", 0)):
        with pytest.raises(ValueError, match=f"SymmetryConfig.{name}"):
            SymmetryConfig(**{name: value})
    with pytest.raises(ValueError, match="hypotheses"):
        InferenceConfig(hypotheses=0)
    with pytest.raises(ValueError, match="symmetry.hypotheses"):
        InferenceConfig(symmetry=SymmetryConfig(hypotheses=0))
    with pytest.raises(ValueError, match="seeded RANSAC"):
        InferenceConfig(pnp=PnPConfig(method="epnp"))
    InferenceConfig(pnp=PnPConfig(method="epnp"), symmetry=SymmetryConfig(hypotheses=1))


def _flat_estimator(config: InferenceConfig) -> PoseEstimator:
    bounds = Bounds(centre=[0.0, 0.0, 0.0], half_extent=[1.0, 1.0, 1.0], scale=1.0)
    cloud = FeatureCloud(points=torch.rand(30, 3), features=torch.randn(30, 12))
    return PoseEstimator(_model(torch.eye(4, dtype=torch.float64), bounds), cloud, config)


def test_large_masks_are_subsampled_evenly_to_max_matches():
    estimator = _flat_estimator(
        InferenceConfig(matching=MatchingConfig(max_matches=20, keep_fraction=1.0))
    )
    rgb = np.random.default_rng(0).integers(0, 255, (40, 40, 3), dtype=np.uint8)
    mask = np.zeros((40, 40), dtype=bool)
    mask[5:35, 5:35] = True
    K = np.array([[50.0, 0, 20], [0, 50.0, 20], [0, 0, 1]])
    prediction = estimator.predict(rgb, K, mask=mask)
    # Expected: every k-th masked crop pixel in raster order, k = (count - 1) / 19.
    rows, cols = np.nonzero(crop_mask(mask, prediction.crop))
    every = np.round(np.linspace(0, len(rows) - 1, 20)).astype(int)
    expected = {(int(c), int(r)) for r, c in zip(rows[every], cols[every], strict=True)}
    assert len(rows) > 20 and {tuple(map(int, p)) for p in prediction.pixels} == expected
    unlimited = _flat_estimator(
        InferenceConfig(matching=MatchingConfig(keep_fraction=1.0, max_matches=10_000))
    )
    assert len(unlimited.predict(rgb, K, mask=mask).pixels) == len(rows)


def test_reduced_mask_pass_gives_a_full_size_mask():
    estimator = _flat_estimator(InferenceConfig(mask_scale=0.5))
    image = np.random.default_rng(1).random((30, 40, 3)).astype(np.float32)
    mask = estimator._predicted_mask(image)
    assert mask.shape == (30, 40) and mask.dtype == bool
    # Against the same pass written out: resize, U-Net, logits resized back, largest component.
    small = torch.from_numpy(cv2.resize(image, (20, 15), interpolation=cv2.INTER_AREA))
    with torch.no_grad():
        logits = estimator.model.cnn(small.permute(2, 0, 1)[None])[1][0].numpy()
    np.testing.assert_array_equal(mask, largest_component(cv2.resize(logits, (40, 30)) > 0))


def test_the_mask_only_pass_gives_the_full_pass_logits():
    estimator = _flat_estimator(InferenceConfig())
    estimator.model.cnn = UNet(12, (4, 8), stem_stride=2).eval()
    image = np.random.default_rng(3).random((27, 38, 3)).astype(np.float32)
    features, logits = estimator._cnn(image)
    assert features.shape == (27, 38, 12)
    torch.testing.assert_close(estimator._mask_logits(image), logits, rtol=0, atol=0)


def test_a_crop_mask_goes_back_onto_the_source_image():
    mask = np.random.default_rng(2).random((40, 40)) > 0.5
    crop = SquareCrop(center=(19.5, 19.5), side=16.0, size=16)  # covers pixels 12..27, scale 1
    back = uncrop_mask(crop_image(mask, crop, nearest=True), crop, mask.shape)
    expected = np.zeros_like(mask)
    expected[12:28, 12:28] = mask[12:28, 12:28]
    np.testing.assert_array_equal(back, expected)


def test_a_refined_mask_past_the_image_border_keeps_the_last_crop():
    # The crop's mask head fires only on the zero padding outside the image: re-cutting would
    # crop around nothing, so the estimator keeps its crop instead of failing.
    estimator = _flat_estimator(InferenceConfig(mask_refinements=2))

    def fake_cnn(image):
        logits = torch.full(image.shape[:2], -1.0)
        if image.shape[0] == 16:  # a crop: positive only in its top-left pixel, off the image
            logits[0, 0] = 1.0
        else:  # the whole image: the object in the top-left corner
            logits[:4, :4] = 1.0
        return torch.randn(*image.shape[:2], 12), logits

    estimator._cnn = fake_cnn
    estimator._mask_logits = lambda image: fake_cnn(image)[1]
    rgb = np.zeros((40, 40, 3), dtype=np.uint8)
    K = np.array([[50.0, 0, 20], [0, 50.0, 20], [0, 0, 1]])
    prediction = estimator.predict(rgb, K)
    assert prediction.mask[:4, :4].all() and prediction.mask.sum() == 16


def _cloud_estimator(points: np.ndarray, features: torch.Tensor, **config) -> PoseEstimator:
    """An estimator whose cloud is ``points`` (object frame = normalised frame, mm)."""
    bounds = Bounds(centre=[0.0, 0.0, 0.0], half_extent=[1.0, 1.0, 1.0], scale=1.0)
    cloud = FeatureCloud(points=torch.as_tensor(points, dtype=torch.float32), features=features)
    model = _model(torch.eye(4, dtype=torch.float64), bounds)
    return PoseEstimator(model, cloud, InferenceConfig(**config))


def test_candidates_are_the_best_matches_far_enough_apart():
    # Cloud diagonal 100 * sqrt(3): separation 0.1 of it is 17.3 mm. Scores for the query 1 e_0:
    # A 10, A' 9 (1 mm from A), B 8, C 7, D 1.
    points = np.array([[0, 0, 0], [1, 0, 0], [50, 0, 0], [0, 50, 0], [100, 100, 100]], float)
    features = torch.zeros(5, 12)
    features[:, 0] = torch.tensor([10.0, 9.0, 8.0, 7.0, 1.0])
    query = torch.zeros(1, 12)
    query[0, 0] = 1.0
    for k, expected in ((2, [0, 2]), (3, [0, 2, 3]), (5, [0, 2, 3, 4])):
        estimator = _cloud_estimator(
            points, features, matching=MatchingConfig(candidates=k, candidate_separation=0.1)
        )
        pixel, paired = estimator.candidate_points(query.repeat(2, 1))
        np.testing.assert_array_equal(pixel, [0] * len(expected) + [1] * len(expected))
        np.testing.assert_allclose(paired, np.concatenate([points[expected]] * 2), atol=1e-5)
    # Separation 0 keeps near neighbours: A and A'.
    estimator = _cloud_estimator(
        points, features, matching=MatchingConfig(candidates=2, candidate_separation=0.0)
    )
    np.testing.assert_allclose(estimator.candidate_points(query)[1], points[:2], atol=1e-5)


def test_candidates_let_pnp_use_every_pixel_of_a_symmetric_object():
    # A two-fold symmetric object (180 deg about z): a point and its symmetric twin have the same
    # feature, and the best match of the left half of the image is the twin. Alone, the best
    # matches explain half of the pixels; with 2 candidates every pixel has an inlier pair and
    # PnP finds the true pose or its symmetric one.
    rng = np.random.default_rng(4)
    half = rng.uniform(-40.0, 40.0, (200, 3))
    twin = half * [-1.0, -1.0, 1.0]
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.array([0.3, -0.4, 0.2]))[0]
    pose[:3, 3] = [5.0, -10.0, 400.0]
    K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
    image = (half @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    pixels = image[:, :2] / image[:, 2:]
    features = torch.randn(200, 12, generator=torch.Generator().manual_seed(0))
    features = features / features.norm(dim=1, keepdim=True)  # unit norm: each its own best
    left = torch.from_numpy(pixels[:, 0] < np.median(pixels[:, 0]))
    cloud_features = torch.cat([features, features * (1 + 1e-3 * left[:, None])])  # twin wins left
    estimator = _cloud_estimator(
        np.concatenate([half, twin]), cloud_features, matching=MatchingConfig(candidates=2)
    )
    best = estimator.correspondences(features, torch.zeros(200))[1]
    np.testing.assert_allclose(best[left.numpy()], twin[left.numpy()], atol=1e-4)
    single = solve_pnp(best, pixels, K)
    pixel, paired = estimator.candidate_points(features)
    assert len(pixel) == 400
    both = solve_pnp(paired, pixels[pixel], K)
    assert len(single.inliers) <= 110 and len(both.inliers) >= 195
    # The cloud is stored in float32 (0.2 px of reprojection noise here): close, not exact.
    found = min(
        (pose, pose @ np.diag([-1.0, -1.0, 1.0, 1.0])), key=lambda p: np.abs(both.pose - p).sum()
    )
    np.testing.assert_allclose(both.pose[:3, :3], found[:3, :3], atol=1e-3)
    np.testing.assert_allclose(both.pose[:3, 3], found[:3, 3], atol=0.1)


def test_the_match_pool_is_each_pixels_best_matches_in_order():
    # Scores for the query 1 e_0: 10, 9, 8, 7, 1 -> the first k points, best first.
    points = np.array([[0, 0, 0], [1, 0, 0], [50, 0, 0], [0, 50, 0], [100, 100, 100]], float)
    features = torch.zeros(5, 12)
    features[:, 0] = torch.tensor([7.0, 10.0, 1.0, 9.0, 8.0])
    query = torch.zeros(2, 12)
    query[:, 0] = torch.tensor([1.0, -1.0])  # the second query ranks them the other way round
    estimator = _cloud_estimator(points, features)
    pool = estimator.match_pool(query, 3)
    np.testing.assert_allclose(pool[0], points[[1, 3, 4]], atol=1e-5)
    np.testing.assert_allclose(pool[1], points[[2, 0, 4]], atol=1e-5)
    assert estimator.match_pool(query, 50).shape == (2, 5, 3)  # no more than the cloud holds


def test_rematching_moves_a_pnp_pose_onto_the_pixels_true_points():
    # Each pixel's best match is a point 4 mm from its true one, whose feature is a little lower
    # (its second best). A pose 1 deg and 8 mm off is pulled onto the true pose.
    rng = np.random.default_rng(5)
    true_points = rng.uniform(-40.0, 40.0, (150, 3))
    decoys = true_points + rng.choice([-4.0, 4.0], (150, 3))
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.array([0.2, 0.3, -0.1]))[0]
    pose[:3, 3] = [2.0, 4.0, 450.0]
    K = np.array([[300.0, 0, 32], [0, 300.0, 32], [0, 0, 1]])
    image = (true_points @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    pixels = image[:, :2] / image[:, 2:]
    features = torch.randn(150, 12, generator=torch.Generator().manual_seed(1))
    features = features / features.norm(dim=1, keepdim=True)
    estimator = _cloud_estimator(
        np.concatenate([true_points, decoys]),
        torch.cat([0.99 * features, features]),
        rematch=RematchConfig(pool=2, pixels=100),
    )
    start = pose.copy()
    start[:3, :3] = cv2.Rodrigues(np.array([0.2 + 0.0175, 0.3, -0.1]))[0]
    start[2, 3] += 8.0
    refined = estimator.rematched(start, pixels, features, K)
    # float32 cloud points: sub-micrometre rounding, so close rather than exact
    np.testing.assert_allclose(refined[:3, :3], pose[:3, :3], atol=1e-5)
    np.testing.assert_allclose(refined[:3, 3], pose[:3, 3], atol=1e-2)


_BOX_HALF = np.array([30.0, 20.0, 15.0])  # mm; the normalised frame is the object frame / 50 mm
_BOX_K = np.array([[200.0, 0.0, 80.0], [0.0, 200.0, 60.0], [0.0, 0.0, 1.0]])


def _box_estimator(**config) -> PoseEstimator:
    """An estimator whose NeRF is a 60 x 40 x 30 mm box (`ConstantBox`), cloud one point."""
    bounds = Bounds(
        centre=[0.0, 0.0, 0.0],
        half_extent=[50.0, 50.0, 50.0],
        scale=50.0,
        hull=np.ones((4, 4, 4), dtype=bool),
    )
    box = ConstantBox(200.0, -_BOX_HALF / 50.0, _BOX_HALF / 50.0)
    stage1 = Stage1Model(box, bounds, torch.eye(4, dtype=torch.float64), Stage1Config())
    stage2 = Stage2Config(
        crop_size=64, unet=UNetConfig(widths=(4,)), feature_field=FeatureFieldConfig(width=8)
    )
    model = Stage2Model(stage1, SirenField(12, 8), UNet(12, (4,)), stage2)
    cloud = FeatureCloud(points=torch.zeros(1, 3), features=torch.randn(1, 12))
    return PoseEstimator(model, cloud, InferenceConfig(**config))


def _box_pose(translation=(10.0, -5.0, 500.0)) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.array([0.5, -0.3, 0.2]))[0]
    pose[:3, 3] = translation
    return pose


def _box_mask(pose: np.ndarray, K: np.ndarray, size: int = 64) -> np.ndarray:
    """``(size, size)`` pixel centres inside the convex hull of the box's projected corners
    (OpenCV, independent of the NeRF renderer)."""
    corners = np.array(np.meshgrid(*[(-h, h) for h in _BOX_HALF])).reshape(3, -1).T
    projected = (corners @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    hull = cv2.convexHull((projected[:, :2] / projected[:, 2:]).astype(np.float32))
    return np.array(
        [[cv2.pointPolygonTest(hull, (u, v), False) > 0 for u in range(size)] for v in range(size)]
    )


def _box_crop(pose: np.ndarray) -> SquareCrop:
    centre = _BOX_K @ pose[:3, 3]
    return SquareCrop(center=(centre[0] / centre[2], centre[1] / centre[2]), side=40.0, size=64)


def test_the_silhouette_correction_moves_a_misplaced_box_back_to_its_distance():
    # The box at 500 mm; the PnP pose is 8 % too far or too near. The correction must restore
    # the distance and the rotation.
    estimator = _box_estimator(silhouette_range=0.15)
    pose = _box_pose()
    crop = _box_crop(pose)
    K_crop = crop.intrinsics(_BOX_K)
    mask = _box_mask(pose, K_crop)
    for factor in (1.08, 0.92):
        misplaced = pose.copy()
        misplaced[:3, 3] *= factor
        corrected = estimator.silhouette_corrected(misplaced, crop, K_crop, mask)
        np.testing.assert_allclose(corrected[:3, :3], pose[:3, :3])
        np.testing.assert_allclose(corrected[:3, 3], pose[:3, 3], rtol=0.015)


def test_the_silhouette_iou_is_the_overlap_of_the_boxs_outlines():
    # Against the hull mask of the true pose: the NeRF's silhouette at a shifted pose overlaps
    # it as the hull masks of the two poses overlap each other (to the outline's pixels).
    estimator = _box_estimator()
    pose = _box_pose()
    crop = _box_crop(pose)
    K_crop = crop.intrinsics(_BOX_K)
    mask = _box_mask(pose, K_crop)
    assert estimator.silhouette_iou(pose, crop, K_crop, mask) > 0.95
    for shift in ((8.0, 0.0, 0.0), (0.0, -5.0, 30.0)):
        moved = _box_pose(pose[:3, 3] + shift)
        other = _box_mask(moved, K_crop)
        expected = (mask & other).sum() / (mask | other).sum()
        assert expected < 0.85
        iou = estimator.silhouette_iou(moved, crop, K_crop, mask)
        assert abs(iou - expected) < 0.03, (shift, iou, expected)
    behind = pose.copy()
    behind[2, 3] = -500.0
    assert estimator.silhouette_iou(behind, crop, K_crop, mask) == 0.0


def test_hypotheses_keep_the_pose_whose_silhouette_fits_the_mask(monkeypatch):
    # PnP replaced by one that answers per seed: seed 0 a pose 8 mm off, seed 1 the true pose,
    # seed 2 nothing. One hypothesis keeps seed 0's pose; three keep the true one.
    import nerffeat_lite.inference.estimator as inference

    pose = _box_pose()
    wrong = _box_pose(pose[:3, 3] + (8.0, 0.0, 0.0))
    seeds = []

    def seeded_pnp(points, pixels, K, config):
        seeds.append(config.seed)
        if config.seed == 2:
            return inference.PnPResult(False, np.full((4, 4), np.nan), np.zeros(0, int), 0, np.nan)
        answer = wrong if config.seed == 0 else pose
        return inference.PnPResult(True, answer.copy(), np.arange(len(points)), len(points), 0.0)

    monkeypatch.setattr(inference, "solve_pnp", seeded_pnp)
    height, width = 120, 160
    image_mask = _box_mask(pose, _BOX_K, size=max(height, width))[:height, :width]
    rgb = np.zeros((height, width, 3), dtype=np.uint8)
    found = {}
    for count in (1, 3):
        estimator = _box_estimator(hypotheses=count, rematch=RematchConfig(pool=0))
        seeds.clear()
        prediction = estimator.predict(rgb, _BOX_K, mask=image_mask)
        assert prediction.success and seeds == list(range(count))
        found[count] = prediction.pose
    np.testing.assert_array_equal(found[1], wrong)
    np.testing.assert_array_equal(found[3], pose)


def _box_with_half_turn_features() -> tuple[np.ndarray, torch.Tensor]:
    """A box's surface points (mm) and features that only its half turn about z leaves alike."""
    points = box_surface()
    return points, torch.from_numpy(half_turn_features(points)).float()


def test_a_symmetry_found_in_the_cloud_gives_pnp_each_matchs_copies():
    # The best matches of the left half of the image are the half-turned copies of the true
    # points (as a symmetric object's CNN may give): alone they explain half of the pixels; with
    # each match's copies under the found half turn PnP explains all of them.
    points, features = _box_with_half_turn_features()
    estimator = _cloud_estimator(points, features)
    assert estimator.symmetric and not estimator.symmetry.continuous
    np.testing.assert_allclose(estimator.symmetry.turns_deg, [0.0, 180.0])
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.array([0.3, -0.4, 0.2]))[0]
    pose[:3, 3] = [5.0, -10.0, 400.0]
    K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
    image = (points @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    pixels = image[:, :2] / image[:, 2:]
    left = pixels[:, 0] < np.median(pixels[:, 0])
    best = np.where(left[:, None], points * [-1.0, -1.0, 1.0], points)
    assert len(solve_pnp(best, pixels, K).inliers) < 0.6 * len(points)
    pixel, paired = estimator.symmetric_candidates(best)
    np.testing.assert_array_equal(pixel, np.repeat(np.arange(len(points)), 2))
    np.testing.assert_allclose(paired[::2], best)
    both = solve_pnp(paired, pixels[pixel], K)
    assert len(both.inliers) >= 0.99 * len(points)
    found = min(
        (pose, pose @ np.diag([-1.0, -1.0, 1.0, 1.0])), key=lambda p: np.abs(both.pose - p).sum()
    )
    np.testing.assert_allclose(both.pose[:3, :3], found[:3, :3], atol=1e-3)
    np.testing.assert_allclose(both.pose[:3, 3], found[:3, 3], atol=0.5)
    # Re-matching chooses among the copies of each pixel's best symmetry.rematch_pool matches.
    assert estimator.match_pool(features[:5], 16).shape == (5, 2 * 2, 3)


def test_a_continuous_symmetry_gives_evenly_spaced_copies_and_none_turns_the_search_off():
    points, features = _box_with_half_turn_features()
    assert _cloud_estimator(points, features, symmetry=SymmetryConfig(search=None)).symmetry is None
    estimator = _cloud_estimator(points, features, symmetry=SymmetryConfig(copies=4))
    estimator.symmetry = dataclasses.replace(
        estimator.symmetry,
        axis=np.array([0.0, 0.0, 1.0]),
        centre=np.zeros(3),
        continuous=True,
        turns_deg=np.arange(0.0, 360.0, 5.0),
    )
    plain = _cloud_estimator(points, features, symmetry=SymmetryConfig(search=None))
    assert estimator.settings.silhouette_range == estimator.config.symmetry.silhouette_range > 0
    assert plain.settings.silhouette_range == 0.0
    assert estimator.settings.hypotheses == estimator.config.symmetry.hypotheses > 1
    assert plain.settings.hypotheses == 1
    pixel, paired = estimator.symmetric_candidates(np.array([[10.0, 0.0, 3.0]]))
    np.testing.assert_array_equal(pixel, [0, 0, 0, 0])
    expected = [[10.0, 0.0, 3.0], [0.0, 10.0, 3.0], [-10.0, 0.0, 3.0], [0.0, -10.0, 3.0]]
    np.testing.assert_allclose(paired, expected, atol=1e-9)


def test_best_matches_only_keeps_each_pixels_best_pair():
    pixels = np.array([[1.0, 1.0], [1.0, 1.0], [2.0, 5.0], [2.0, 5.0]])
    points = np.arange(12.0).reshape(4, 3)
    prediction = PosePrediction(
        True, np.eye(4), 4.0, None, np.ones((4, 4), bool), pixels, points, np.arange(4), 0.0, {}
    )
    assert prediction.best_matches_only() is prediction  # one pair per pixel already
    paired = dataclasses.replace(prediction, best_pairs=np.array([0, 2]))
    best = paired.best_matches_only()
    np.testing.assert_array_equal(best.pixels, pixels[[0, 2]])
    np.testing.assert_array_equal(best.points, points[[0, 2]])
    assert len(best.inliers) == 0 and best.best_pairs is None
