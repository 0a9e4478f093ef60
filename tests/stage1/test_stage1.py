import dataclasses
import math
import shutil

import cv2
import numpy as np
import pytest
import torch

from data_synth import SynthConfig, generate_dataset, make_object
from nerffeat_lite.bop import BopError
from nerffeat_lite.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from nerffeat_lite.geometry.cameras import project_points
from nerffeat_lite.stage1.artifacts import load_stage1, save_stage1, stage1_cache_path, stage1_model
from nerffeat_lite.stage1.evaluate import chamfer_to_model, evaluate_stage1, render_views
from nerffeat_lite.stage1.train import Stage1Config, fit_stage1, pseudo_huber
from nerffeat_lite.views import load_views

TINY = Stage1Config(
    crop_size=24,
    steps=200,
    rays_per_step=512,
    n_samples=24,
    coarse_resolution=16,
    grid_resolution=24,
    upsample_at=0.5,
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    config = SynthConfig(
        objects=("gadget",),
        train_views=12,
        test_views=3,
        occluded_test_views=0,
        width=64,
        height=48,
    )
    return generate_dataset(root / "data", config, progress=False)


@pytest.fixture(scope="module")
def views(dataset):
    return load_views(dataset, 1, TINY.crop_size)


@pytest.fixture(scope="module")
def fitted(views):
    return fit_stage1(views, TINY, seed=0, progress=False)


def test_views_are_segmented_crops_whose_poses_project_the_object_into_the_mask(views):
    assert views.images.shape == (12, 24, 24, 3)
    assert (views.images[~views.masks] == 0).all()
    torch.testing.assert_close(views.world_to_camera[0], torch.eye(4, dtype=torch.float64))
    origin = (
        views.anchor[:3, 3].expand(len(views), 1, 3).contiguous()
    )  # object origin, anchor frame
    pixels, _ = project_points(views.K, views.world_to_camera, origin)
    u, v = pixels[:, 0].round().long().T
    assert views.masks[torch.arange(len(views)), v, u].all()


def test_pseudo_huber_is_quadratic_near_zero_and_linear_far():
    small, large = torch.tensor([1e-3], dtype=torch.float64), torch.tensor([10.0])
    assert pseudo_huber(small, 0.1).item() == pytest.approx(0.5 * 1e-6, rel=1e-3)
    assert pseudo_huber(large, 0.1).item() == pytest.approx(0.1 * 10.0 - 0.01, rel=1e-3)


def test_loss_decreases_on_a_tiny_problem(fitted):
    losses = [h["loss"] for h in fitted.history]
    assert len(losses) == TINY.steps
    assert sum(losses[-5:]) / 5 < 0.5 * sum(losses[:5]) / 5


def test_training_is_reproducible_with_a_seed(views):
    short = dataclasses.replace(TINY, steps=5)
    runs = [fit_stage1(views, short, seed=seed, progress=False) for seed in (0, 0, 1)]
    losses = [[h["loss"] for h in run.history] for run in runs]
    assert losses[0] == losses[1] and losses[0] != losses[2]


def test_checkpoint_round_trip_is_exact(tmp_path, dataset, views, fitted):
    path = tmp_path / "stage1.pt"
    save_stage1(fitted, path)
    loaded = load_stage1(path)
    for name, value in fitted.field.state_dict().items():
        assert torch.equal(value, loaded.field.state_dict()[name])
    torch.testing.assert_close(loaded.anchor, fitted.anchor, rtol=0, atol=0)
    assert loaded.bounds.scale == fitted.bounds.scale and loaded.config == fitted.config
    a, b = render_views(fitted, views, 16)[0], render_views(loaded, views, 16)[0]
    assert torch.equal(a.colour, b.colour)


def test_corrupted_checkpoint_gives_a_one_line_error_naming_the_file(tmp_path, fitted):
    path = tmp_path / "stage1.pt"
    save_stage1(fitted, path)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CheckpointError, match="stage1.pt") as error:
        load_stage1(path)
    assert "\n" not in str(error.value)


def test_a_checkpoint_of_another_version_gives_a_one_line_error_naming_the_file(tmp_path, fitted):
    path = tmp_path / "stage1.pt"
    save_stage1(fitted, path)
    payload = load_checkpoint(path)
    # The grid field's layout before the channels-last lattice: (1, K, R, R, R).
    payload["field_state"]["grid"] = payload["field_state"]["grid"].permute(3, 0, 1, 2)[None]
    save_checkpoint(path, payload)
    with pytest.raises(CheckpointError, match="stage1.pt: does not fit") as error:
        load_stage1(path)
    assert "\n" not in str(error.value)
    payload["config"]["renamed_setting"] = 1
    save_checkpoint(path, payload)
    with pytest.raises(CheckpointError, match="TypeError"):
        load_stage1(path)


def test_changed_configuration_misses_the_cache(tmp_path, monkeypatch, dataset):
    monkeypatch.setenv("NERFFEAT_CACHE", str(tmp_path))
    config = dataclasses.replace(TINY, steps=3)
    first, cached = stage1_model(dataset, 1, config, progress=False)
    assert not cached
    _, cached = stage1_model(dataset, 1, config, progress=False)
    assert cached
    changed = dataclasses.replace(config, lr_grid=0.01)
    assert stage1_cache_path(dataset, 1, changed, 0) != stage1_cache_path(dataset, 1, config, 0)
    assert stage1_cache_path(dataset, 1, config, 1) != stage1_cache_path(dataset, 1, config, 0)
    _, cached = stage1_model(dataset, 1, changed, progress=False)
    assert not cached


def test_held_out_metrics_have_sane_ranges(dataset, views, fitted):
    held_out = load_views(
        dataset, 1, TINY.crop_size, split="test", anchor=views.anchor, with_depth=True
    )
    metrics = evaluate_stage1(fitted, held_out, n_samples=16)
    assert 5.0 < metrics.psnr < 60.0 and 0.5 <= metrics.iou <= 1.0
    assert metrics.depth_error_mm >= 0.0 and len(metrics.per_view_psnr) == 3
    # A model that has learnt no geometry renders empty silhouettes: IoU 0, depth error undefined
    # (NaN), not an exception (notebook 02's time-budgeted MLP on a busy machine).
    renders = render_views(fitted, held_out, n_samples=16)
    empty = [dataclasses.replace(r, silhouette=torch.zeros_like(r.silhouette)) for r in renders]
    blank = evaluate_stage1(fitted, held_out, n_samples=16, renders=empty)
    assert blank.iou == 0.0 and math.isnan(blank.depth_error_mm)


def test_bad_configuration_is_rejected():
    with pytest.raises(ValueError, match="field must be"):
        Stage1Config(field="voxels")


def test_chamfer_to_model_is_small_for_the_model_itself_and_grows_with_a_shift(dataset):
    mesh = make_object("gadget").mesh.copy()
    assert chamfer_to_model(mesh, dataset, 1)["mean"] < 1.0
    mesh.apply_translation([30.0, 0.0, 0.0])
    assert chamfer_to_model(mesh, dataset, 1)["mean"] > 5.0


def test_an_empty_training_mask_is_a_one_line_file_error(dataset, tmp_path):
    copy = tmp_path / "data"
    shutil.copytree(dataset, copy)
    mask_path = sorted((copy / "train" / "000001" / "mask_visib").glob("*.png"))[3]
    cv2.imwrite(str(mask_path), np.zeros((48, 64), dtype=np.uint8))
    with pytest.raises(BopError, match="mask is empty") as error:
        load_views(copy, 1, TINY.crop_size)
    assert str(mask_path) in str(error.value) and "\n" not in str(error.value)
