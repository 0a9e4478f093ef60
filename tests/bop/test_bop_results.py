"""PoseEstimate and the BOP results CSV: exact round trip, atomic writes, checked reads."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nerffeat_lite.bop import (
    HEADER,
    BopError,
    PoseEstimate,
    read_results_csv,
    write_results_csv,
)
from nerffeat_lite.bop import results as results_module


def _estimates(n=6, seed=0):
    rng = np.random.default_rng(seed)
    rotations = Rotation.random(n, random_state=seed).as_matrix()
    return [
        PoseEstimate(
            scene_id=1 + i // 3,
            im_id=i // 2,
            obj_id=1 + i % 2,
            score=float(rng.uniform(0, 1)) / 3,
            R=rotations[i],
            t=rng.uniform([-100, -100, 200], [100, 100, 1200]),
            time=[0.1 + 0.2, 1e-17, -1.0][i // 2],  # per image: shared by its estimates
        )
        for i in range(n)
    ]


def test_round_trip_is_exact(tmp_path):
    path = tmp_path / "results.csv"
    estimates = _estimates()
    write_results_csv(path, estimates)
    read = read_results_csv(path)
    assert len(read) == len(estimates)
    for a, b in zip(estimates, read, strict=True):
        assert (a.scene_id, a.im_id, a.obj_id) == (b.scene_id, b.im_id, b.obj_id)
        assert a.score == b.score and a.time == b.time
        assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t)
        assert b.R.dtype == b.t.dtype == np.float64


def test_file_layout(tmp_path):
    path = tmp_path / "results.csv"
    estimate = PoseEstimate(2, 7, 5, 0.5, np.eye(3), [1.0, -2.5, 300.0], 0.25)
    write_results_csv(path, [estimate])
    assert (
        path.read_text()
        == f"{HEADER}\n2,7,5,0.5,1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0,1.0 -2.5 300.0,0.25\n"
    )
    assert HEADER == "scene_id,im_id,obj_id,score,R,t,time"


def test_numpy_scalars_are_written_as_plain_numbers(tmp_path):
    path = tmp_path / "results.csv"
    estimate = PoseEstimate(np.int64(1), np.int32(0), 1, np.float32(0.5), np.eye(3), np.zeros(3))
    write_results_csv(path, [estimate])
    assert (
        path.read_text().splitlines()[1]
        == "1,0,1,0.5,1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0,0.0 0.0 0.0,-1.0"
    )


def test_empty_results(tmp_path):
    path = tmp_path / "results.csv"
    write_results_csv(path, [])
    assert read_results_csv(path) == []


def test_estimate_checks_shapes():
    with pytest.raises(ValueError, match=r"R must have shape \(3, 3\)"):
        PoseEstimate(1, 0, 1, 1.0, np.eye(4), np.zeros(3))
    with pytest.raises(ValueError, match=r"t must have shape \(3,\)"):
        PoseEstimate(1, 0, 1, 1.0, np.eye(3), np.zeros((3, 1)))
    with pytest.raises(TypeError):
        PoseEstimate(1.5, 0, 1, 1.0, np.eye(3), np.zeros(3))


def _assert_nothing_written(folder, before):
    assert sorted(os.listdir(folder)) == before


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"t": [0.0, math.nan, 500.0]}, "t has non-finite values"),
        ({"score": math.inf}, "score has non-finite values"),
        ({"R": 2 * np.eye(3)}, "R is not a rotation"),
        ({"time": -0.5}, "time must be -1 or non-negative"),
        ({"obj_id": -1}, "obj_id must be non-negative"),
    ],
)
def test_invalid_estimate_writes_nothing(tmp_path, change, words, assert_bop_error):
    path = tmp_path / "results.csv"
    good = _estimates()
    fields = {
        "scene_id": 9,
        "im_id": 9,
        "obj_id": 1,
        "score": 1.0,
        "R": np.eye(3),
        "t": np.zeros(3),
        "time": 1.0,
    }
    bad = PoseEstimate(**(fields | change))
    with pytest.raises(BopError) as error:
        write_results_csv(path, [*good, bad])
    assert_bop_error(error, path, "estimate 6 (scene 9, image 9)", words)
    _assert_nothing_written(tmp_path, [])


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "results.csv"
    write_results_csv(path, _estimates())
    old = path.read_bytes()
    bad = PoseEstimate(1, 0, 1, math.nan, np.eye(3), np.zeros(3))
    with pytest.raises(BopError):
        write_results_csv(path, [*_estimates(seed=1), bad])
    assert path.read_bytes() == old
    _assert_nothing_written(tmp_path, ["results.csv"])


def test_failure_while_replacing_leaves_no_temporary_file(tmp_path, monkeypatch):
    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(results_module.os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_results_csv(tmp_path / "results.csv", _estimates())
    _assert_nothing_written(tmp_path, [])


def test_times_must_agree_within_an_image(tmp_path, assert_bop_error):
    path = tmp_path / "results.csv"
    a = PoseEstimate(1, 0, 1, 1.0, np.eye(3), np.zeros(3), 0.5)
    b = PoseEstimate(1, 0, 2, 1.0, np.eye(3), np.zeros(3), 0.25)
    with pytest.raises(BopError) as error:
        write_results_csv(path, [a, b])
    assert_bop_error(error, path, "estimate 1", "differs from 0.5")
    _assert_nothing_written(tmp_path, [])


def test_missing_folder(tmp_path, assert_bop_error):
    with pytest.raises(BopError) as error:
        write_results_csv(tmp_path / "no" / "results.csv", _estimates())
    assert_bop_error(error, tmp_path / "no", "missing folder")


def test_missing_results_file(tmp_path, assert_bop_error):
    with pytest.raises(BopError) as error:
        read_results_csv(tmp_path / "results.csv")
    assert_bop_error(error, tmp_path / "results.csv", "missing file")


@pytest.mark.parametrize(
    "header", ["", "scene_id,im_id,obj_id,score,R,t", "im_id,scene_id,obj_id,score,R,t,time"]
)
def test_bad_header(tmp_path, header, assert_bop_error):
    path = tmp_path / "results.csv"
    path.write_text(f"{header}\n1,0,1,1.0,1 0 0 0 1 0 0 0 1,0 0 0,-1\n")
    with pytest.raises(BopError) as error:
        read_results_csv(path)
    assert_bop_error(error, path, "line 1: header must be")


_GOOD_ROW = "1,0,1,0.5,1 0 0 0 1 0 0 0 1,1 2 300,0.25"


@pytest.mark.parametrize(
    ("row", "words"),
    [
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 1,1 2 300", "expected 7 fields, got 6"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 1,1 2 300,0.25,9", "expected 7 fields, got 8"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0,1 2 300,0.25", "R must have 9 numbers, got 8"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 1,1 2,0.25", "t must have 3 numbers, got 2"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 1,1 x 300,0.25", "t has a value that is not a number"),
        ("1,0,1,nan,1 0 0 0 1 0 0 0 1,1 2 300,0.25", "score has non-finite values"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 inf,1 2 300,0.25", "R has non-finite values"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 -1,1 2 300,0.25", "R is not a rotation"),
        ("1,-2,1,0.5,1 0 0 0 1 0 0 0 1,1 2 300,0.25", "im_id must be a non-negative integer"),
        ("1,0,1.5,0.5,1 0 0 0 1 0 0 0 1,1 2 300,0.25", "obj_id must be a non-negative integer"),
        ("1,0,1,0.5,1 0 0 0 1 0 0 0 1,1 2 300,-3", "time must be -1 or non-negative"),
        ("1,0,2,0.5,1 0 0 0 1 0 0 0 1,1 2 300,0.5", "time 0.5 differs from 0.25"),
    ],
)
def test_bad_row(tmp_path, row, words, assert_bop_error):
    path = tmp_path / "results.csv"
    path.write_text(f"{HEADER}\n{_GOOD_ROW}\n\n{row}\n")
    with pytest.raises(BopError) as error:
        read_results_csv(path)
    assert_bop_error(error, path, f"line 4: {words}")


def test_reads_what_other_tools_write(tmp_path):
    path = tmp_path / "results.csv"
    path.write_text(
        f"\ufeff{HEADER}\r\n{_GOOD_ROW}\r\n 2 , 3 , 4 ,1e-3, 1 0 0 0 1 0 0 0 1 , 0 0 1 , -1 \r\n"
    )
    first, second = read_results_csv(path)
    assert (first.scene_id, first.im_id, first.obj_id, first.score, first.time) == (
        1,
        0,
        1,
        0.5,
        0.25,
    )
    np.testing.assert_array_equal(first.t, [1.0, 2.0, 300.0])
    assert (second.scene_id, second.im_id, second.obj_id, second.score, second.time) == (
        2,
        3,
        4,
        1e-3,
        -1.0,
    )
