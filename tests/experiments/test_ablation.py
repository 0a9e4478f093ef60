import dataclasses
import json

import numpy as np
import pytest
import torch

from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.experiments import ablation
from nerffeat_lite.experiments.ablation import (
    AblationRow,
    _cache_path,
    _source_cnn,
    _training_views,
    evenly_spaced,
    run_row,
    run_rows,
)
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.stage2.artifacts import stage2_model


@pytest.fixture()
def series(tiny_series, monkeypatch):
    config, cache, _ = tiny_series
    monkeypatch.setenv("NERFFEAT_CACHE", str(cache))
    return config


def test_evenly_spaced_keeps_the_anchor_and_spreads():
    assert evenly_spaced(60, 12) == list(range(0, 60, 5))
    assert evenly_spaced(5, 5) == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError):
        evenly_spaced(5, 6)


def test_rows_validate_and_label():
    assert AblationRow().is_pipeline
    row = AblationRow(train_views=12, masks="eroded")
    assert not row.is_pipeline
    assert row.label() == "gadget, 12 views, eroded masks (2 px)"
    longer = AblationRow(object="brick", steps=3200)
    assert not longer.is_pipeline and longer.label() == "brick, 3200 steps"
    baseline = AblationRow(object="brick", method="regression", steps=3200)
    assert not baseline.is_pipeline and baseline.label() == "brick, regression, 3200 steps"
    started = AblationRow(object="brick", cnn_from="gadget")
    assert not started.is_pipeline and started.label() == "brick, U-Net from the gadget"
    bad_rows = (
        {"method": "dino"},
        {"masks": "sam"},
        {"train_views": 1},
        {"object": "teapot"},
        {"stages": 3},
        {"stages": 1, "method": "regression"},
        {"candidates": 0},
        {"candidates": 3, "method": "regression"},
        {"pnp_iterations": 0},
        {"cloud_symmetry": 0},
        {"steps": 0},
        {"cnn_from": "teapot"},
        {"cnn_from": "gadget"},
        {"object": "brick", "cnn_from": "gadget", "method": "regression"},
        {"object": "brick", "cnn_from": "gadget", "stages": 1},
    )
    for bad in bad_rows:
        with pytest.raises(ValueError):
            AblationRow(**bad)


def test_inference_only_rows_keep_the_pipelines_training():
    row = AblationRow(object="ring", candidates=6, pnp_iterations=5000)
    assert row.is_pipeline  # the cached models are reused; only inference changes
    assert row.label() == "ring, 6 candidates, 5000 PnP iterations"
    base = InferenceConfig()
    changed = row.inference(base)
    assert changed.matching.candidates == 6 and changed.pnp.iterations == 5000
    assert dataclasses.replace(changed, matching=base.matching, pnp=base.pnp) == base
    assert AblationRow().inference(base) == base
    plain = AblationRow(object="ring", cloud_symmetry=False)
    assert plain.is_pipeline and plain.label() == "ring, no cloud symmetry"
    assert plain.inference(base) == dataclasses.replace(
        base, symmetry=dataclasses.replace(base.symmetry, search=None)
    )


def test_a_cnn_from_row_starts_from_that_objects_pipeline_unet(series):
    root = synthetic_dataset(series.data, progress=False)
    assert _source_cnn(AblationRow(object="brick"), series, root, False) is None
    source = _source_cnn(AblationRow(object="brick", cnn_from="gadget"), series, root, False)
    pipeline, _ = stage2_model(root, 1, series.stage1, series.stage2, series.seed, False)
    for a, b in zip(source.state_dict().values(), pipeline.cnn.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_training_views_follow_the_row(series):
    root = synthetic_dataset(series.data, progress=False)
    obj_id = make_object("gadget").obj_id
    plain = _training_views(root, obj_id, AblationRow(), 20, False, 0)
    fewer = _training_views(root, obj_id, AblationRow(train_views=4), 20, False, 0)
    assert len(plain) == 12 and fewer.im_ids == [plain.im_ids[k] for k in (0, 3, 6, 9)]
    assert np.array_equal(fewer.world_to_camera[0], plain.world_to_camera[0])  # the anchor
    eroded = _training_views(root, obj_id, AblationRow(masks="eroded"), 20, False, 0)
    dilated = _training_views(root, obj_id, AblationRow(masks="dilated"), 20, False, 0)
    # Crops are cut around the degraded masks, so compare areas relative to the crop.
    assert eroded.masks.float().mean() < plain.masks.float().mean() < dilated.masks.float().mean()


def test_a_row_runs_caches_and_its_numbers_come_from_the_run(series):
    row = AblationRow(train_views=6)
    result = run_row(row, series, progress=False)
    path = _cache_path(row, series)
    assert json.loads(path.read_text()) == result
    assert result["label"] == row.label()
    for variant in ("rgb", "rgb_gt_mask", "rgbd"):
        parts = result["poses"][variant]
        assert parts["clean"]["count"] == 3 and parts["occluded"]["count"] == 1
        for summary in parts.values():
            assert 0.0 <= summary["adds_recall"] <= 1.0
    assert result["seconds"]["stage1"] > 0 and result["seconds"]["stage2"] > 0
    c = result["consistency"]
    assert 0.0 <= c["identity"] <= c["single"] <= c["any"] <= 1.0
    # Computed, not stored: without the cache the same seed gives the same numbers again.
    path.unlink()
    again = run_row(row, series, progress=False)
    assert again["poses"] == result["poses"]
    # Another configuration is another cache entry.
    other = dataclasses.replace(series, seed=1)
    assert _cache_path(row, other) != path


class _Stop(Exception):
    pass


def test_a_regression_row_trains_for_its_steps(series, monkeypatch):
    seen = []

    def recording(stage1, views, config, **kwargs):
        seen.append(config.steps)
        raise _Stop  # the configuration is what is tested; skip the training

    monkeypatch.setattr(ablation, "fit_regression", recording)
    row = AblationRow(object="brick", method="regression", train_views=6, steps=7)
    with pytest.raises(_Stop):
        run_row(row, series, progress=False)
    assert seen == [7]
    assert not _cache_path(row, series).exists()  # nothing half-written


def test_run_rows_in_two_workers_gives_one_result_per_row(series):
    rows = [
        AblationRow(object="brick", method="regression", train_views=6),
        AblationRow(object="brick", train_views=6, batch_images=1),
        AblationRow(train_views=6, stages=1),
        AblationRow(object="brick", train_views=6, cnn_from="gadget"),
    ]
    results = run_rows(rows, series, workers=2, progress=False)
    assert [r["label"] for r in results] == [r.label() for r in rows]
    assert all(_cache_path(r, series).exists() for r in rows)
    assert results[2]["seconds"]["stage1"] == 0.0  # one joint run, counted as stage 2
    # A second call reads the cache (same values, no training).
    assert run_rows(rows, series, workers=2, progress=False) == results
