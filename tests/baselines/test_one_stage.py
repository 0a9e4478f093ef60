import dataclasses

import numpy as np
import pytest
import torch

from data_synth import make_object
from nerffeat_lite.baselines.one_stage import fit_one_stage
from nerffeat_lite.stage2.infonce import info_nce
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.views import load_views


@pytest.fixture(scope="module")
def trained(tiny_series):
    config, _, root = tiny_series
    obj_id = make_object("gadget").obj_id
    segmented = load_views(root, obj_id, config.stage1.crop_size)
    unsegmented = load_views(root, obj_id, config.stage2.crop_size, segment=False)
    stage2 = dataclasses.replace(config.stage2, steps=80, warmup_steps=5)
    model = fit_one_stage(segmented, unsegmented, config.stage1, stage2, seed=0, progress=False)
    return config, model, segmented


def test_geometry_and_features_learn_together(trained):
    _, model, _ = trained
    history = model.history
    assert len(history) == 80 and model.stage1.history is history
    geometry = [h["geometry"] for h in history]
    assert np.mean(geometry[-10:]) < 0.7 * np.mean(geometry[:5])
    # Positives count only where rays hit the forming surface (silhouette > 0.5), so the
    # contrastive loss starts at or near 0; the features then learn: it ends below its chance
    # level ln(J + 1).
    contrastive = [h["contrastive"] for h in history]
    assert max(contrastive) > 0.0
    chance = float(info_nce(torch.zeros(1, 1, 2), torch.zeros(1, 1, 2), torch.zeros(64, 2)))
    assert np.mean(contrastive[-10:]) < chance


def test_the_grid_was_upsampled_and_renders_the_object(trained):
    config, model, views = trained
    assert model.stage1.field.resolution == config.stage1.grid_resolution
    surfaces = surface_maps(model.stage1, views, config.stage2.surface_samples)
    # The joint geometry covers part of the masks (before training: none, see the first test's
    # zero contrastive loss). It covers less than stage 1 alone after as many steps (about 0.2
    # vs 0.7 here): the contrastive gradient moves the density too, the paper's reason for two
    # stages.
    assert surfaces.valid.sum() > 0.1 * views.masks.sum()


def test_mismatched_views_are_refused(trained):
    config, _, views = trained
    with pytest.raises(ValueError, match="same views"):
        fit_one_stage(views, views.subset([0, 1]), config.stage1, config.stage2, progress=False)


def test_the_joint_run_is_capped_by_both_stages_time_not_stage_two_alone(tiny_series):
    config, _, root = tiny_series
    obj_id = make_object("gadget").obj_id
    segmented = load_views(root, obj_id, config.stage1.crop_size)
    unsegmented = load_views(root, obj_id, config.stage2.crop_size, segment=False)
    # Stage 2's cap alone would stop the run before its first step.
    stage2 = dataclasses.replace(config.stage2, steps=3, warmup_steps=1, max_seconds=1e-9)
    stage1 = dataclasses.replace(config.stage1, max_seconds=600.0)
    model = fit_one_stage(segmented, unsegmented, stage1, stage2, seed=0, progress=False)
    assert len(model.history) == 3
