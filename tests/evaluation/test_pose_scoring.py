import dataclasses

import numpy as np
import pytest

from data_synth import make_object
from nerffeat_lite.bop import BopDataset, load_models_info
from nerffeat_lite.evaluation.pose_scoring import evaluate_depth_correction, evaluate_poses
from nerffeat_lite.inference.estimator import PoseEstimator
from nerffeat_lite.inference.prediction import PosePrediction
from nerffeat_lite.stage2.artifacts import stage2_model
from nerffeat_lite.stage2.evaluate import feature_cloud
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.views import load_views


class _Oracle:
    """Returns the ground-truth pose of each image (looked up by its intrinsics and size), or a
    pose shifted by ``offset_mm`` along x, and records what it was given."""

    def __init__(self, frames, offset_mm=0.0, fail=False):
        self.poses = [f.T_m2c for f in frames]
        self.Ks = [f.K for f in frames]
        self.offset_mm, self.fail, self.calls, self.count = offset_mm, fail, [], 0

    def predict(self, rgb, K, mask=None, depth_mm=None):
        self.calls.append((mask is not None, depth_mm is not None))
        pose = self.poses[self.count].copy()
        assert np.allclose(K, self.Ks[self.count])
        self.count += 1
        pose[0, 3] += self.offset_mm
        if self.fail:
            pose = np.full((4, 4), np.nan)
        empty = np.zeros((0, 2))
        return PosePrediction(
            not self.fail, pose, 1.0, None, mask, empty, np.zeros((0, 3)), empty, 0.0, {}
        )


@pytest.fixture(scope="module")
def dataset(tiny_series):
    config, _, root = tiny_series
    obj_id = make_object("gadget").obj_id
    return root, obj_id, BopDataset(root, "test").frames(obj_id=obj_id)


def test_true_poses_score_one_and_parts_split_by_visibility(dataset):
    root, obj_id, frames = dataset
    evaluation = evaluate_poses(_Oracle(frames), root, obj_id, progress=False)
    assert evaluation.summary["all"]["add_recall"] == 1.0
    assert evaluation.summary["all"]["ar"] == 1.0
    assert evaluation.summary["clean"]["count"] == 3
    assert evaluation.summary["occluded"]["count"] == 1
    assert [e.add for e in evaluation.errors] == pytest.approx([0.0] * 4, abs=1e-6)


def test_a_shift_of_a_fifth_diameter_fails_add_and_misses_count(dataset):
    root, obj_id, frames = dataset
    offset = 0.2 * load_models_info(root)[obj_id].diameter
    shifted = evaluate_poses(_Oracle(frames, offset_mm=offset), root, obj_id, progress=False)
    # A pure translation error: ADD equals it exactly at every image, twice the 0.1 d threshold.
    assert [e.add for e in shifted.errors] == pytest.approx([offset] * 4)
    assert shifted.summary["all"]["add_recall"] == 0.0
    missed = evaluate_poses(_Oracle(frames, fail=True), root, obj_id, progress=False)
    assert missed.summary["all"]["add_recall"] == 0.0
    assert all(np.isinf(e.add) for e in missed.errors)


def test_the_variant_decides_what_the_estimator_sees(dataset):
    root, obj_id, frames = dataset
    oracle = _Oracle(frames)
    evaluate_poses(oracle, root, obj_id, gt_mask=True, depth=True, progress=False)
    assert oracle.calls == [(True, True)] * 4
    oracle = _Oracle(frames)
    evaluate_poses(oracle, root, obj_id, progress=False)
    assert oracle.calls == [(False, False)] * 4


def test_the_depth_correction_of_an_rgb_evaluation_equals_the_rgbd_variant(
    tiny_series, monkeypatch
):
    config, cache, root = tiny_series
    monkeypatch.setenv("NERFFEAT_CACHE", str(cache))
    obj_id = make_object("gadget").obj_id
    model, _ = stage2_model(root, obj_id, config.stage1, config.stage2, config.seed, False)
    views = load_views(root, obj_id, config.stage2.crop_size, segment=False)
    surfaces = surface_maps(model.stage1, views, config.stage2.surface_samples)
    cloud = feature_cloud(model, surfaces, config.inference.cloud_spacing)
    # This checks the correction's bookkeeping, not accuracy. The tiny model matches nearly every
    # pixel to the same few cloud points, where PnP finds no pose; so the dataset's masks (its
    # own find no object), matches spread evenly over the cloud, and a PnP threshold wide enough
    # to accept them make sure that the RGB predictions have poses to correct.
    loose = dataclasses.replace(config.inference.pnp, reprojection_error_px=50.0)
    estimator = PoseEstimator(model, cloud, dataclasses.replace(config.inference, pnp=loose))

    def spread_matches(features, mask_logits):
        picks = np.linspace(0, len(estimator.cloud_points) - 1, len(features)).astype(int)
        return features.new_ones(len(features)), estimator.cloud_points[picks]

    monkeypatch.setattr(estimator, "correspondences", spread_matches)
    rgb = evaluate_poses(estimator, root, obj_id, gt_mask=True, progress=False)
    direct = evaluate_poses(estimator, root, obj_id, gt_mask=True, depth=True, progress=False)
    corrected = evaluate_depth_correction(estimator, rgb, root, obj_id)
    assert any(p.success for p in rgb.predictions)
    for a, b, c in zip(direct.predictions, corrected.predictions, rgb.predictions, strict=True):
        np.testing.assert_array_equal(a.pose, b.pose)
        assert a.depth_shift_mm == b.depth_shift_mm
        if c.success:  # only z moved, by the shift
            np.testing.assert_array_equal(b.pose[:, :3], c.pose[:, :3])
            assert b.pose[2, 3] == c.pose[2, 3] + b.depth_shift_mm
    assert any(p.depth_shift_mm != 0.0 for p in corrected.predictions)
    assert direct.summary == corrected.summary


def test_the_depth_correction_refuses_frames_without_depth(dataset):
    root, obj_id, frames = dataset
    rgb = evaluate_poses(_Oracle(frames), root, obj_id, progress=False)
    rgb.frames[1] = dataclasses.replace(rgb.frames[1], depth_path=None)
    with pytest.raises(ValueError, match=f"no depth image for im_id \\[{frames[1].im_id}\\]"):
        evaluate_depth_correction(None, rgb, root, obj_id)
