import dataclasses

import numpy as np
import pytest
import torch

from data_synth import make_object
from nerffeat_lite.baselines.regression import RegressionEstimator, fit_regression
from nerffeat_lite.bop import BopDataset, load_mask, load_rgb
from nerffeat_lite.geometry.crops import crop_image
from nerffeat_lite.inference.cloud_frame import object_points
from nerffeat_lite.stage1.train import fit_stage1
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.views import load_views


@pytest.fixture(scope="module")
def setup(tiny_series):
    config, _, root = tiny_series
    obj_id = make_object("gadget").obj_id
    stage1 = fit_stage1(
        load_views(root, obj_id, config.stage1.crop_size), config.stage1, progress=False
    )
    views = load_views(root, obj_id, config.stage2.crop_size, segment=False)
    surfaces = surface_maps(stage1, views, config.stage2.surface_samples)
    return config, root, obj_id, stage1, views, surfaces


def _coordinate_error(model, views, surfaces):
    """Mean distance (normalised units) between regressed and NeRF surface coordinates on the
    un-augmented training views."""
    with torch.no_grad():
        coordinates, _ = model.cnn(views.images.permute(0, 3, 1, 2))
    predicted = coordinates.permute(0, 2, 3, 1)[surfaces.valid]
    return (predicted - surfaces.points[surfaces.valid]).norm(dim=-1).mean().item()


def test_the_baseline_learns_coordinates_with_geometry_frozen(setup):
    config, _, _, stage1, views, surfaces = setup
    before = {k: v.clone() for k, v in stage1.field.state_dict().items()}
    one_step = dataclasses.replace(config.stage2, steps=1, warmup_steps=1)
    untrained = fit_regression(stage1, views, one_step, progress=False, surfaces=surfaces)
    longer = dataclasses.replace(config.stage2, steps=150, warmup_steps=10)
    model = fit_regression(stage1, views, longer, seed=0, progress=False, surfaces=surfaces)
    for key, value in stage1.field.state_dict().items():
        assert torch.equal(value, before[key]), key
    losses = [h["coordinates"] for h in model.history]
    assert np.mean(losses[-20:]) < 0.6 * np.mean(losses[:5])
    assert _coordinate_error(model, views, surfaces) < 0.7 * _coordinate_error(
        untrained, views, surfaces
    )


def test_the_same_seed_reproduces_the_baseline(setup):
    config, _, _, stage1, views, surfaces = setup
    runs = [
        fit_regression(stage1, views, config.stage2, seed=4, progress=False, surfaces=surfaces)
        for _ in range(2)
    ]
    assert [h["loss"] for h in runs[0].history] == [h["loss"] for h in runs[1].history]


def test_the_estimator_solves_poses_from_regressed_points(setup):
    config, root, obj_id, stage1, views, surfaces = setup
    model = fit_regression(stage1, views, config.stage2, progress=False, surfaces=surfaces)
    estimator = RegressionEstimator(model, config.inference)
    frame = BopDataset(root, "test").frames(obj_id=obj_id)[0]
    rgb = load_rgb(frame.rgb_path)
    prediction = estimator.predict(rgb, frame.K, mask=load_mask(frame.mask_visib_path))
    assert prediction.success
    assert np.isfinite(prediction.pose).all()
    # The 3D points handed to PnP are the CNN's coordinates at those crop pixels, mapped from
    # the normalised frame to the object frame (mm): recompute them independently.
    crop = crop_image(rgb.astype(np.float32) / 255.0, prediction.crop)
    with torch.no_grad():
        coordinates, _ = model.cnn(torch.from_numpy(crop).permute(2, 0, 1)[None])
    u, v = prediction.pixels.astype(int).T
    expected = object_points(stage1, coordinates[0, :, v, u].T)
    assert len(expected) >= 4
    np.testing.assert_allclose(prediction.points, expected, atol=1e-6)
    # Re-matching's pool is the regressed coordinate alone (a regression has no other match).
    pool = estimator.match_pool(coordinates[0, :, v, u].T, 16)
    assert pool.shape == (len(expected), 1, 3)
    np.testing.assert_allclose(pool[:, 0], expected, atol=1e-6)
