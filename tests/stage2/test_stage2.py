import copy
import dataclasses

import cv2
import numpy as np
import pytest
import torch

from data_synth import SynthConfig, generate_dataset
from nerffeat_lite.bop import load_models_info
from nerffeat_lite.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from nerffeat_lite.geometry.cameras import project_points
from nerffeat_lite.stage1.train import Stage1Config, fit_stage1
from nerffeat_lite.stage2 import config as stage2_config
from nerffeat_lite.stage2 import unet
from nerffeat_lite.stage2.artifacts import (
    load_stage2,
    save_stage2,
    stage2_cache_path,
    stage2_model,
)
from nerffeat_lite.stage2.augment import AugmentConfig
from nerffeat_lite.stage2.config import FeatureFieldConfig, Stage2Config, UNetConfig
from nerffeat_lite.stage2.evaluate import (
    cnn_outputs,
    evaluate_stage2,
    feature_cloud,
    true_surface_points,
)
from nerffeat_lite.stage2.surface import surface_maps, thin_points
from nerffeat_lite.stage2.train import (
    TrainingBatches,
    cnn_outputs_at,
    fit_stage2,
    sample_features,
    untrained_stage2,
)
from nerffeat_lite.stage2.unet import UNet
from nerffeat_lite.views import load_views

STAGE1 = Stage1Config(
    crop_size=24,
    steps=150,
    rays_per_step=512,
    n_samples=24,
    coarse_resolution=16,
    grid_resolution=24,
    upsample_at=0.5,
)
TINY = Stage2Config(
    crop_size=24,
    steps=40,
    batch_images=4,
    positives_per_image=32,
    negatives=64,
    unet=UNetConfig(widths=(4, 8)),
    feature_field=FeatureFieldConfig(width=16),
    warmup_steps=5,
    surface_samples=24,
    backgrounds=4,
    augment=AugmentConfig(erase_p=0.2, shift_out_p=0.2),
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    config = SynthConfig(
        objects=("gadget",),
        train_views=10,
        test_views=3,
        occluded_test_views=0,
        width=64,
        height=48,
    )
    return generate_dataset(tmp_path_factory.mktemp("synth") / "data", config, progress=False)


@pytest.fixture(scope="module")
def views(dataset):
    return load_views(dataset, 1, 24, segment=False)


@pytest.fixture(scope="module")
def stage1(views):
    return fit_stage1(views, STAGE1, seed=0, progress=False)


@pytest.fixture(scope="module")
def surfaces(stage1, views):
    return surface_maps(stage1, views, n_samples=24)


@pytest.fixture(scope="module")
def trained(stage1, views, surfaces):
    before = {k: v.clone() for k, v in stage1.field.state_dict().items()}
    model = fit_stage2(stage1, views, TINY, seed=0, progress=False, surfaces=surfaces)
    return model, before


def test_surface_points_project_back_onto_their_pixels(stage1, views, surfaces):
    poses = torch.as_tensor(stage1.bounds.normalise_pose(views.world_to_camera.numpy()))
    n, size = surfaces.valid.shape[:2]
    pixels, _ = project_points(views.K, poses, surfaces.points.reshape(n, -1, 3).double())
    v, u = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
    expected = torch.stack([u, v], -1).reshape(1, -1, 2).double().expand(n, -1, -1)
    valid = surfaces.valid.reshape(n, -1)
    assert valid.float().mean() > 0.2
    assert (pixels - expected)[valid].abs().max() < 1e-3
    assert not (surfaces.valid & ~views.masks).any()


def test_surface_points_lie_on_the_true_surface(dataset, stage1, views, surfaces):
    depth_views = load_views(dataset, 1, 24, with_depth=True)
    truth = torch.as_tensor(stage1.bounds.to_normalised(true_surface_points(depth_views).double()))
    both = surfaces.valid & (depth_views.depths > 0)
    error = (surfaces.points.double() - truth)[both].norm(dim=-1) * stage1.bounds.scale
    diameter = load_models_info(dataset)[1].diameter
    # The tiny stage 1 (24 px crops, 10 views) is crude; a wrong frame would miss by a diameter.
    assert float(error.median()) < 0.2 * diameter


def test_thin_points_keeps_the_point_nearest_each_cell_centre():
    points = torch.tensor([[0.1, 0.1, 0.1], [0.26, 0.24, 0.25], [0.9, 0.1, 0.1], [0.7, 0.2, 0.3]])
    thinned = thin_points(points, spacing=0.5)
    # Cell (0,0,0) has centre (0.25,)*3: the second point is nearer. Cell (1,0,0): the fourth.
    torch.testing.assert_close(thinned, points[[1, 3]])


def test_sample_features_reads_integer_pixels_exactly():
    images = torch.rand(2, 5, 7, 9)
    pixels = torch.tensor(
        [[[0.0, 0.0], [8.0, 6.0], [3.0, 2.0]], [[4.0, 5.0], [1.0, 1.0], [8.0, 0.0]]]
    )
    sampled = sample_features(images, pixels)
    for b in range(2):
        for p, (u, v) in enumerate(pixels[b].long().tolist()):
            torch.testing.assert_close(sampled[b, p], images[b, :, v, u])


@pytest.mark.parametrize(
    "stride, size", [(1, (21, 30)), (2, (24, 24)), (2, (19, 26)), (3, (20, 17))]
)
def test_cnn_outputs_at_integer_pixels_equal_the_upsampled_forward(stride, size):
    torch.manual_seed(0)
    cnn = UNet(feature_dim=5, widths=(4, 8), stem_stride=stride)
    images = torch.rand(2, 3, *size)
    height, width = size
    # Every pixel, corners and edges included (where the upsampling clamps).
    v, u = torch.meshgrid(torch.arange(height), torch.arange(width), indexing="ij")
    pixels = torch.stack([u, v], -1).reshape(1, -1, 2).float().expand(2, -1, -1)
    features, logits = cnn(images)
    sampled, sampled_logits = cnn_outputs_at(cnn, images, pixels)
    expected = features.permute(0, 2, 3, 1).reshape(2, -1, 5)
    torch.testing.assert_close(sampled, expected, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(sampled_logits, logits, rtol=0, atol=0)


def test_sample_features_with_a_stride_reads_the_upsampling_source_point():
    # 1-D ramp along u: value = column index of the low-resolution image.
    low = torch.arange(4.0).repeat(3, 1)[None, None]  # (1, 1, 3, 4)
    pixels = torch.tensor([[[0.0, 0.0], [1.0, 2.0], [2.5, 1.0], [7.0, 5.0]]])
    sampled = sample_features(low, pixels, stride=2)[0, :, 0]
    # u -> (u + 0.5) / 2 - 0.5, clamped to [0, 3]: 0 -> -0.25 (clamped 0), 1 -> 0.25, 2.5 -> 1.0,
    # 7 -> 3.25 (clamped 3).
    torch.testing.assert_close(sampled, torch.tensor([0.0, 0.25, 1.0, 3.0]))


def test_true_surface_points_reproject_with_their_depth(dataset):
    views = load_views(dataset, 1, 24, split="test", with_depth=True, segment=False)
    points = true_surface_points(views)
    n = len(views)
    pixels, depth = project_points(
        views.K, views.world_to_camera, points.reshape(n, -1, 3).double()
    )
    known = (views.depths > 0).reshape(n, -1)
    torch.testing.assert_close(
        depth[known].float(), views.depths.reshape(n, -1)[known], rtol=1e-4, atol=1e-2
    )


def test_geometry_stays_frozen(trained, stage1):
    model, before = trained
    for key, value in stage1.field.state_dict().items():
        assert torch.equal(value, before[key]), key
    assert model.stage1 is stage1


def test_losses_decrease(trained):
    model, _ = trained
    history = model.history
    first = sum(h["loss"] for h in history[:8]) / 8
    last = sum(h["loss"] for h in history[-8:]) / 8
    assert last < first


def test_evaluation_figures_are_in_range(dataset, trained, views, surfaces):
    model, _ = trained
    held_out = load_views(
        dataset, 1, 24, split="test", anchor=views.anchor, with_depth=True, segment=False
    )
    metrics = evaluate_stage2(
        model, held_out, feature_cloud(model, surfaces), load_models_info(dataset)[1].diameter
    )
    assert 0.0 <= metrics.correspondence_accuracy <= 1.0
    assert 0.0 <= metrics.mask_iou <= 1.0
    assert metrics.per_view_accuracy.shape == (len(held_out),)
    # The IoUs, recomputed here: every positive logit (raw) and its largest 8-connected component.
    _, logits = cnn_outputs(model, held_out.images)
    raw, largest = [], []
    for view_logits, mask in zip(logits.float().numpy(), held_out.masks.numpy(), strict=True):
        positive = view_logits > 0
        _, labels = cv2.connectedComponents(positive.astype(np.uint8), connectivity=8)
        areas = np.bincount(labels[positive], minlength=2)
        kept = labels == int(np.argmax(areas[1:])) + 1 if positive.any() else positive
        raw.append((positive & mask).sum() / max((positive | mask).sum(), 1))
        largest.append((kept & mask).sum() / max((kept | mask).sum(), 1))
    assert metrics.mask_iou_raw == pytest.approx(np.mean(raw), abs=1e-6)
    assert metrics.mask_iou == pytest.approx(np.mean(largest), abs=1e-6)


def test_symmetric_accuracy_matches_an_object_frame_computation(dataset, trained, views, surfaces):
    """Up to a 180 deg turn about the object's z axis: the fraction computed here in the object
    frame (points moved by T_0^-1) equals the one evaluate_stage2 computes in the anchor frame."""
    model, _ = trained
    held_out = load_views(
        dataset, 1, 24, split="test", anchor=views.anchor, with_depth=True, segment=False
    )
    cloud = feature_cloud(model, surfaces)
    diameter = load_models_info(dataset)[1].diameter
    turn = np.diag([-1.0, -1.0, 1.0, 1.0])
    metrics = evaluate_stage2(
        model, held_out, cloud, diameter, symmetries=np.stack([np.eye(4), turn])
    )
    plain = evaluate_stage2(model, held_out, cloud, diameter, symmetries=np.eye(4)[None])
    assert plain.symmetric_accuracy == pytest.approx(plain.correspondence_accuracy)
    object_from_anchor = np.linalg.inv(model.stage1.anchor.double().numpy())

    def to_object(points):
        return points @ object_from_anchor[:3, :3].T + object_from_anchor[:3, 3]

    matched_all = to_object(model.stage1.bounds.from_normalised(cloud.points.double().numpy()))
    truth = true_surface_points(held_out).double().numpy()
    features, _ = cnn_outputs(model, held_out.images)
    hits = []
    for k in range(len(held_out)):
        pixels = (held_out.masks[k] & (held_out.depths[k] > 0)).numpy()
        best = (features[k][torch.as_tensor(pixels)] @ cloud.features.T).argmax(dim=1).numpy()
        matched, true = matched_all[best], to_object(truth[k][pixels])
        turned = true @ turn[:3, :3].T
        nearest = np.minimum(
            np.linalg.norm(matched - true, axis=1), np.linalg.norm(matched - turned, axis=1)
        )
        hits.append(nearest < 0.1 * diameter)
    assert metrics.symmetric_accuracy == pytest.approx(np.concatenate(hits).mean(), abs=2e-3)
    assert metrics.symmetric_accuracy >= metrics.correspondence_accuracy
    with pytest.raises(ValueError, match="symmetries"):
        evaluate_stage2(model, held_out, cloud, diameter, symmetries=np.eye(4))


def test_same_seed_same_model(stage1, views, surfaces):
    config = dataclasses.replace(TINY, steps=3)
    a = fit_stage2(stage1, views, config, seed=3, progress=False, surfaces=surfaces)
    b = fit_stage2(stage1, views, config, seed=3, progress=False, surfaces=surfaces)
    assert [h["loss"] for h in a.history] == [h["loss"] for h in b.history]


def test_checkpoint_round_trip_is_exact(tmp_path, trained):
    model, _ = trained
    save_stage2(model, tmp_path / "stage2.pt", tmp_path / "stage1.pt")
    loaded = load_stage2(tmp_path / "stage2.pt")
    assert loaded.config == model.config
    for a, b in ((loaded.cnn, model.cnn), (loaded.feature_field, model.feature_field)):
        for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
            assert ka == kb and torch.equal(va, vb)
    images = torch.rand(2, 3, 24, 24)
    torch.testing.assert_close(loaded.cnn(images)[0], model.cnn(images)[0], rtol=0, atol=0)


def test_a_stage1_checkpoint_is_not_a_stage2_checkpoint(tmp_path, trained):
    model, _ = trained
    save_stage2(model, tmp_path / "s2.pt", tmp_path / "s1.pt")
    with pytest.raises(CheckpointError, match="not a stage-2 checkpoint"):
        load_stage2(tmp_path / "s1.pt")


def test_cache_key_follows_configuration_and_seed(dataset):
    path = stage2_cache_path(dataset, 1, STAGE1, TINY, 0)
    assert path == stage2_cache_path(dataset, 1, STAGE1, TINY, 0)
    assert path != stage2_cache_path(dataset, 1, STAGE1, dataclasses.replace(TINY, steps=41), 0)
    assert path != stage2_cache_path(dataset, 1, STAGE1, TINY, 1)
    assert path != stage2_cache_path(dataset, 1, dataclasses.replace(STAGE1, steps=151), TINY, 0)


def test_stage2_model_trains_once_then_loads(dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("NERFFEAT_CACHE", str(tmp_path))
    config = dataclasses.replace(TINY, steps=2)
    first, cached_first = stage2_model(dataset, 1, STAGE1, config, progress=False)
    second, cached_second = stage2_model(dataset, 1, STAGE1, config, progress=False)
    assert (cached_first, cached_second) == (False, True)
    assert first.history == second.history


def test_config_checks(stage1, views):
    with pytest.raises(ValueError, match="steps"):
        Stage2Config(steps=0)
    with pytest.raises(ValueError, match="crop_size"):
        fit_stage2(stage1, views, dataclasses.replace(TINY, crop_size=32), progress=False)


def test_untrained_model_is_the_initialisation_of_training(stage1, views, surfaces):
    config = dataclasses.replace(TINY, steps=1, lr_cnn=0.0, lr_field=0.0)
    trained_zero_lr = fit_stage2(stage1, views, config, seed=5, progress=False, surfaces=surfaces)
    untrained = untrained_stage2(stage1, config, seed=5)
    # Parameters only: the training step's forward pass moves BatchNorm's running statistics.
    for a, b in (
        (trained_zero_lr.cnn, untrained.cnn),
        (trained_zero_lr.feature_field, untrained.feature_field),
    ):
        pairs = zip(a.named_parameters(), b.named_parameters(), strict=True)
        for (ka, va), (kb, vb) in pairs:
            assert ka == kb and torch.equal(va, vb)


def test_an_initial_cnn_starts_the_unet_and_is_left_alone(stage1, views, surfaces, trained):
    source = trained[0].cnn
    before = {k: v.clone() for k, v in source.state_dict().items()}
    config = dataclasses.replace(TINY, steps=1, lr_cnn=0.0, lr_field=0.0)
    started = fit_stage2(
        stage1, views, config, seed=5, progress=False, surfaces=surfaces, initial_cnn=source
    )
    pairs = zip(started.cnn.named_parameters(), source.named_parameters(), strict=True)
    for (ka, va), (kb, vb) in pairs:
        assert ka == kb and torch.equal(va, vb)
    assert all(torch.equal(v, before[k]) for k, v in source.state_dict().items())
    # The feature field is the seed's random one, as without an initial U-Net.
    untrained = untrained_stage2(stage1, config, seed=5)
    for a, b in zip(
        started.feature_field.parameters(), untrained.feature_field.parameters(), strict=True
    ):
        assert torch.equal(a, b)
    # And a real run from it trains (the U-Net moves away from its start).
    moved = fit_stage2(
        stage1, views, TINY, seed=5, progress=False, surfaces=surfaces, initial_cnn=source
    )
    assert not torch.equal(moved.cnn.head.weight, source.head.weight)


def test_an_initial_cnn_of_another_architecture_is_refused(stage1, views, surfaces):
    other = UNet(TINY.feature_dim, (8, 8), TINY.unet.stem_stride, norm=TINY.unet.norm)
    with pytest.raises(ValueError, match="initial_cnn must be a UNet"):
        fit_stage2(stage1, views, TINY, progress=False, surfaces=surfaces, initial_cnn=other)


def test_the_model_does_not_depend_on_the_prefetching_worker(stage1, views, surfaces):
    models = [
        fit_stage2(
            stage1, views, TINY, seed=0, progress=False, surfaces=surfaces, batch_workers=workers
        )
        for workers in (1, 0)
    ]
    for a, b in zip(
        models[0].cnn.state_dict().values(), models[1].cnn.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b)
    assert models[0].history[-1]["loss"] == models[1].history[-1]["loss"]


def test_batches_leave_the_global_random_state_alone(views, surfaces):
    batches = TrainingBatches(views, surfaces, TINY, seed=0)
    state = torch.get_rng_state()
    first = batches.next()
    assert torch.equal(torch.get_rng_state(), state)
    torch.rand(100)  # other draws between batches do not change the stream
    second = batches.next()
    again = TrainingBatches(views, surfaces, TINY, seed=0)
    assert torch.equal(again.next().augmented.images, first.augmented.images)
    assert torch.equal(again.next().augmented.images, second.augmented.images)


def test_auto_dtype_becomes_the_one_this_cpu_runs_fast(monkeypatch):
    monkeypatch.setattr(stage2_config, "native_bfloat16", lambda: True)
    assert Stage2Config().unet.dtype == "bfloat16"
    monkeypatch.setattr(stage2_config, "native_bfloat16", lambda: False)
    assert Stage2Config().unet.dtype == "float32"
    assert UNetConfig(dtype="bfloat16").dtype == "bfloat16"  # a choice is kept
    with pytest.raises(ValueError, match="UNetConfig.dtype"):
        UNetConfig(dtype="float16")


def test_a_bfloat16_checkpoint_runs_in_float32_without_native_bfloat16(
    tmp_path, trained, monkeypatch
):
    model = copy.deepcopy(trained[0])
    model.cnn.compute_dtype = "bfloat16"
    save_stage2(model, tmp_path / "stage2.pt", tmp_path / "stage1.pt")
    monkeypatch.setattr(unet, "native_bfloat16", lambda: False)
    loaded = load_stage2(tmp_path / "stage2.pt")
    assert loaded.cnn.compute_dtype == "float32"
    for (ka, va), (kb, vb) in zip(
        loaded.cnn.state_dict().items(), model.cnn.state_dict().items(), strict=True
    ):
        assert ka == kb and torch.equal(va, vb)


def test_an_evaluating_callback_does_not_change_the_training(stage1, views, surfaces):
    # The callback evaluates in eval mode; BatchNorm must go on training in train mode after it
    # (running statistics updated, batch statistics used), so the model is the one trained
    # without a callback.
    config = dataclasses.replace(TINY, steps=6)
    plain = fit_stage2(stage1, views, config, seed=2, progress=False, surfaces=surfaces)

    def evaluate(step, model):
        cnn_outputs(model, views.images[:2])

    watched = fit_stage2(
        stage1,
        views,
        config,
        seed=2,
        progress=False,
        surfaces=surfaces,
        callback=evaluate,
        callback_every=1,
    )
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in watched.cnn.modules())
    for (ka, va), (kb, vb) in zip(
        plain.cnn.state_dict().items(), watched.cnn.state_dict().items(), strict=True
    ):
        assert ka == kb and torch.equal(va, vb)


def test_cnn_outputs_restore_the_training_mode(trained, views):
    model = copy.deepcopy(trained[0])
    model.cnn.train()
    cnn_outputs(model, views.images[:2])
    assert model.cnn.training


def test_a_checkpoint_from_before_the_norm_upsample_and_dilation_options_loads_as_written(
    tmp_path, stage1, views
):
    # Written before the options existed: GroupNorm, bilinear upsampling, no dilation.
    unet = dataclasses.replace(TINY.unet, norm="group", upsample="bilinear")
    config = dataclasses.replace(TINY, steps=2, unet=unet)
    model = fit_stage2(stage1, views, config, seed=0, progress=False)
    save_stage2(model, tmp_path / "stage2.pt", tmp_path / "stage1.pt")
    payload = load_checkpoint(tmp_path / "stage2.pt")
    del payload["cnn_config"]["norm"], payload["config"]["unet"]["norm"]
    del payload["cnn_config"]["upsample"], payload["config"]["unet"]["upsample"]
    del payload["cnn_config"]["bottleneck_dilation"]
    del payload["config"]["unet"]["bottleneck_dilation"]
    save_checkpoint(tmp_path / "old.pt", payload)
    loaded = load_stage2(tmp_path / "old.pt")
    assert loaded.config.unet.bottleneck_dilation == 1 == loaded.cnn.bottleneck_dilation
    assert loaded.config.unet.norm == "group" and loaded.cnn.norm == "group"
    assert loaded.config.unet.upsample == "bilinear" and loaded.cnn.upsample == "bilinear"
    images = torch.rand(2, 3, 24, 24)
    torch.testing.assert_close(loaded.cnn(images)[0], model.cnn(images)[0], rtol=0, atol=0)


def test_unet_norm_mask_weights_and_background_context_are_checked():
    with pytest.raises(ValueError, match="UNetConfig.norm"):
        UNetConfig(norm="layer")
    with pytest.raises(ValueError, match="UNetConfig.upsample"):
        UNetConfig(upsample="bicubic")
    with pytest.raises(ValueError, match="UNetConfig.bottleneck_dilation"):
        UNetConfig(bottleneck_dilation=0)
    with pytest.raises(ValueError, match="FeatureFieldConfig.width"):
        FeatureFieldConfig(width=0)
    with pytest.raises(ValueError, match="mask_dice"):
        Stage2Config(mask_dice=-1.0)
    with pytest.raises(ValueError, match="background_context"):
        Stage2Config(background_context=0.5)
