"""Checkpoints: exact round trips, atomic saves, and one clear error for every bad file."""

import numpy as np
import pytest
import torch

from nerffeat_lite.checkpoints import (
    FORMAT,
    CheckpointError,
    cached_artifact_path,
    load_checkpoint,
    rebuilding,
    save_checkpoint,
)
from nerffeat_lite.geometry.bounds import Bounds


def payload():
    generator = torch.Generator().manual_seed(0)
    return {
        "weights": torch.nn.Linear(3, 2).state_dict(),
        "grid": torch.randn(4, 5, 6, generator=generator),
        "half": torch.randn(7, generator=generator).to(torch.bfloat16),
        "mask": torch.rand(3, 3, generator=generator) > 0.5,
        "steps": torch.arange(10)[::3],
        "config": {"lr": 1e-3, "profile": "quick", "views": [1, 2, 3], "seed": 0, "cuda": False},
        "history": [(0, 1.5), (100, 0.25)],
        "note": None,
        7: "int keys too",
    }


def assert_same(a, b):
    assert type(a) is type(b)
    if isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.contiguous().view(torch.uint8).equal(b.contiguous().view(torch.uint8))  # bitwise
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for key in a:
            assert_same(a[key], b[key])
    elif isinstance(a, list | tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    else:
        assert a == b


def assert_checkpoint_error(path, match):
    with pytest.raises(CheckpointError, match=match) as info:
        load_checkpoint(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    return message


def test_round_trip_is_exact(tmp_path):
    original = payload()
    path = save_checkpoint(tmp_path / "deep" / "run.pt", original)
    assert path == tmp_path / "deep" / "run.pt"
    loaded = load_checkpoint(path)
    assert_same(original, loaded)
    assert [p.name for p in path.parent.iterdir()] == ["run.pt"]


def test_saving_again_replaces_the_file(tmp_path):
    path = tmp_path / "run.pt"
    save_checkpoint(path, {"step": 1})
    save_checkpoint(path, {"step": 2})
    assert load_checkpoint(path) == {"step": 2}


def test_bounds_survive_a_checkpoint(tmp_path):
    hull = np.zeros((8, 8, 8), dtype=bool)
    hull[2:5, 3, 1:7] = True
    bounds = Bounds([1.0, -2.0, 300.0], [40.0, 30.0, 20.0], 44.0, hull)
    save_checkpoint(tmp_path / "b.pt", {"bounds": bounds.to_dict()})
    again = Bounds.from_dict(load_checkpoint(tmp_path / "b.pt")["bounds"])
    np.testing.assert_array_equal(again.centre, bounds.centre)
    np.testing.assert_array_equal(again.hull, hull)
    assert again.scale == bounds.scale


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_damaged_files_raise_checkpoint_error_naming_the_path(tmp_path, damage):
    path = save_checkpoint(tmp_path / "run.pt", payload())
    data = path.read_bytes()
    path.write_bytes(
        {"truncated": data[: len(data) // 2], "garbage": b"\x00not a zip\xff" * 50, "empty": b""}[
            damage
        ]
    )
    assert_checkpoint_error(path, "cannot read checkpoint")


def test_missing_file_and_folder(tmp_path):
    assert_checkpoint_error(tmp_path / "nope.pt", "missing file")
    assert_checkpoint_error(tmp_path, "not a file")


@pytest.mark.parametrize(
    "content",
    [
        {"weights": torch.ones(2)},
        torch.ones(2),
        {"format": "nerffeat-lite/2", "payload": {}},
        {"format": FORMAT, "payload": [1, 2]},
    ],
    ids=["dict-without-format", "bare-tensor", "other-version", "payload-not-dict"],
)
def test_torch_files_that_are_not_our_checkpoints_are_rejected(tmp_path, content):
    path = tmp_path / "foreign.pt"
    torch.save(content, path)
    assert_checkpoint_error(path, "checkpoint")


def test_unsafe_pickles_are_refused_without_running_them(tmp_path):
    path = tmp_path / "unsafe.pt"
    torch.save({"format": FORMAT, "payload": {"array": np.zeros(3)}}, path)
    assert_checkpoint_error(path, "not a safe torch file")


def test_bad_payload_is_rejected_before_anything_is_written(tmp_path):
    with pytest.raises(
        CheckpointError, match=r"payload\['config'\]\['fn'\] is a builtins.function"
    ):
        save_checkpoint(tmp_path / "run.pt", {"config": {"fn": lambda: 0}})
    with pytest.raises(CheckpointError, match=r"payload\['psnr'\]\[1\] is a numpy.float64"):
        save_checkpoint(tmp_path / "run.pt", {"psnr": [1.0, np.float64(2.0)]})
    with pytest.raises(CheckpointError, match="payload must be a dict"):
        save_checkpoint(tmp_path / "run.pt", [torch.ones(1)])
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_temporary_file_and_keeps_the_old_checkpoint(tmp_path, monkeypatch):
    path = save_checkpoint(tmp_path / "run.pt", {"step": 1})

    def broken_save(obj, handle):
        handle.write(b"partial bytes")
        raise OSError("No space left on device")

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(OSError, match="No space"):
        save_checkpoint(path, {"step": 2})
    assert [p.name for p in tmp_path.iterdir()] == ["run.pt"]
    assert load_checkpoint(path) == {"step": 1}


def test_cached_artifact_path_lives_under_the_cache_root(tmp_path, monkeypatch):
    monkeypatch.setenv("NERFFEAT_CACHE", str(tmp_path))
    assert cached_artifact_path("stage1", "3f2a9c0d1e4b") == tmp_path / "stage1" / "3f2a9c0d1e4b.pt"
    for kind, key in [("", "k"), ("stage1", "../x"), ("a/b", "k"), ("stage1", ".."), (1, "k")]:
        with pytest.raises(ValueError, match="plain, non-empty name"):
            cached_artifact_path(kind, key)


def test_error_message_is_one_line():
    error = CheckpointError("a/b.pt", "line one\nline two")
    assert str(error) == "a/b.pt: line one line two"
    assert isinstance(error, ValueError)


def test_rebuilding_reports_a_payload_that_does_not_fit_and_lets_bugs_through(tmp_path):
    path = tmp_path / "model.pt"
    payload = {"config": {}}
    does_not_fit = pytest.raises(CheckpointError, match="model.pt: does not fit .* KeyError: 'cnn'")
    with does_not_fit, rebuilding(path):
        payload["cnn"]
    own = pytest.raises(CheckpointError, match="^elsewhere.pt: its own problem$")
    with own, rebuilding(path):
        raise CheckpointError("elsewhere.pt", "its own problem")
    with pytest.raises(ZeroDivisionError), rebuilding(path):
        payload["ratio"] = 1 / len(payload["config"])
