"""The public API: fit, save, load_run, predict and the split-level result rows."""

import dataclasses

import numpy as np
import pytest
import torch
from tiny_fit import TINY_DATA, TINY_FIT

import nerffeat_lite
from data_synth import generate_dataset
from nerffeat_lite.bop import BopDataset, load_rgb
from nerffeat_lite.errors import FileProblem
from nerffeat_lite.inference.config import InferenceConfig, MatchingConfig

TINY = dataclasses.replace(
    TINY_FIT, inference=InferenceConfig(matching=MatchingConfig(max_matches=100))
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return generate_dataset(tmp_path_factory.mktemp("synth") / "data", TINY_DATA, progress=False)


@pytest.fixture(scope="module")
def run(dataset):
    return nerffeat_lite.fit(dataset, 1, config=TINY, seed=3, progress=False)


def test_fit_describes_the_run(run, dataset):
    assert run.obj_id == 1 and run.inference == TINY.inference
    assert run.info["seed"] == 3 and run.info["profile"] == "quick"
    assert run.info["train_views"] == 10 and run.info["cloud_points"] == len(run.cloud.points)
    assert set(run.info["seconds"]) >= {"load", "stage1", "surfaces", "stage2", "total"}
    assert run.cloud.points.shape[1] == 3
    assert run.cloud.features.shape == (len(run.cloud.points), TINY.stage2.feature_dim)


def test_a_saved_run_loads_and_predicts_the_same_poses(run, dataset, tmp_path):
    folder = run.save(tmp_path / "run")
    loaded = nerffeat_lite.load_run(folder)
    assert loaded.obj_id == 1 and loaded.inference == run.inference
    torch.testing.assert_close(loaded.cloud.points, run.cloud.points)
    torch.testing.assert_close(loaded.cloud.features, run.cloud.features)
    frame = BopDataset(dataset, "test").frames(obj_id=1)[0]
    rgb = load_rgb(frame.rgb_path)
    first, second = run.predict(rgb, frame.K), loaded.predict(rgb, frame.K)
    assert first.score == second.score
    if first.pose is not None:
        np.testing.assert_allclose(second.pose, first.pose, atol=1e-9)
    assert set(first.seconds) >= {"mask", "cnn", "matching", "pnp", "total"}


def test_predict_split_yields_one_row_per_image_with_a_pose(run, dataset):
    frames = run.split_frames(dataset, "test")
    assert len(frames) == 3
    rows = list(run.predict_split(dataset, "test", progress=False))
    assert len(rows) <= len(frames)
    for row in rows:
        assert row.obj_id == 1 and row.R.shape == (3, 3) and row.t.shape == (3,) and row.time > 0
    with pytest.raises(ValueError, match="mask must be"):
        run.split_frames(dataset, "test", mask="sam")


def test_a_black_image_has_no_pose(run):
    prediction = run.predict(np.zeros((48, 64, 3), np.uint8), np.eye(3), mask=np.zeros((48, 64)))
    assert prediction.pose is None and prediction.score == 0.0


def test_fit_refuses_other_devices_and_missing_data(tmp_path):
    with pytest.raises(ValueError, match="device"):
        nerffeat_lite.fit(tmp_path, 1, config=TINY, device="tpu")
    with pytest.raises(FileProblem, match="missing folder"):
        nerffeat_lite.fit(tmp_path / "nothing", 1, config=TINY)
    with pytest.raises(FileProblem, match="not a run folder"):
        nerffeat_lite.load_run(tmp_path)
