"""The command line: fit, predict, evaluate on a tiny dataset, and one-line errors for bad input.

One tiny fit is shared by the module (a hidden hook: `nerffeat_lite.cli.preset` is patched to
return a config that trains in seconds). It runs on a copy of the train split alone, without
``models/``; prediction runs on a copy of the test split without ``scene_gt*.json``.
"""

import contextlib
import dataclasses
import io
import json
import runpy
import shutil
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tiny_fit import TINY_DATA, TINY_FIT

from data_synth import generate_dataset
from nerffeat_lite import cli
from nerffeat_lite.bop import HEADER, BopDataset, PoseEstimate, read_results_csv, write_results_csv
from nerffeat_lite.checkpoints import load_checkpoint, save_checkpoint
from nerffeat_lite.errors import FileProblem
from nerffeat_lite.inference.estimator import PoseEstimator
from nerffeat_lite.run_folder import RUN_FILES, RUN_FORMAT, check_run_target, read_run_json


def _run(argv: list) -> tuple[int, str, str]:
    """``cli.main(argv)`` with stdout and stderr captured (for module-scoped fixtures)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main([str(arg) for arg in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return generate_dataset(tmp_path_factory.mktemp("synth") / "data", TINY_DATA, progress=False)


@pytest.fixture(scope="module")
def train_only(dataset, tmp_path_factory) -> Path:
    """The train split alone: no models/, no test split."""
    root = tmp_path_factory.mktemp("train_only") / "data"
    shutil.copytree(dataset / "train", root / "train")
    return root


@pytest.fixture(scope="module")
def test_only(dataset, tmp_path_factory) -> Path:
    """The test split without scene_gt.json and scene_gt_info.json (and without models/)."""
    root = tmp_path_factory.mktemp("test_only") / "data"
    shutil.copytree(dataset / "test", root / "test", ignore=shutil.ignore_patterns("scene_gt*"))
    return root


@pytest.fixture(scope="module")
def fitted(train_only, tmp_path_factory) -> SimpleNamespace:
    run = tmp_path_factory.mktemp("runs") / "run"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cli, "preset", lambda name: dataclasses.replace(TINY_FIT, profile=name))
        code, out, err = _run(
            ["fit", "--dataset", train_only, "--obj-id", 1, "--out", run, "--profile", "quick"]
            + ["--seed", 3]
        )
    assert code == 0, err
    return SimpleNamespace(run=run, out=out, err=err)


@pytest.fixture(scope="module")
def predicted(fitted, test_only, tmp_path_factory) -> SimpleNamespace:
    """predict --mask gt --depth, recording every PoseEstimator.predict result."""
    results = tmp_path_factory.mktemp("predicted") / "results.csv"
    predictions = []
    original = PoseEstimator.predict

    def spy(self, *args, **kwargs):
        predictions.append(original(self, *args, **kwargs))
        return predictions[-1]

    argv = ["predict", "--run", fitted.run, "--dataset", test_only, "--split", "test"]
    argv += ["--obj-id", 1, "--out", results, "--mask", "gt", "--depth"]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(PoseEstimator, "predict", spy)
        code, out, err = _run(argv)
    assert code == 0, err
    return SimpleNamespace(results=results, out=out, predictions=predictions)


def _fails(capsys, argv: list, fragment: str) -> str:
    """Run ``argv``: exit code 2, nothing on stdout, one line on stderr holding ``fragment``."""
    code = cli.main([str(arg) for arg in argv])
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ") and fragment in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------------------------------------
# fit


def test_fit_writes_a_run_from_the_train_split_alone(fitted, train_only):
    assert sorted(p.name for p in train_only.iterdir()) == ["train"]  # no models/, no test/
    assert sorted(p.name for p in fitted.run.iterdir()) == sorted(RUN_FILES)
    info = read_run_json(fitted.run)
    assert info["obj_id"] == 1 and info["seed"] == 3 and info["profile"] == "quick"
    assert info["stage2_crop_size"] == 24 and info["train_views"] == 10
    assert info["dataset"] == str(train_only.resolve())
    assert "created" in info and info["seconds"]["total"] > 0
    summary = " ".join(fitted.out.split())
    assert summary.startswith("Fitted obj_id 1 of") and "stage 1" in summary
    for name in RUN_FILES:
        assert str(fitted.run / name) in summary
    assert "stage 1" in fitted.err and "stage 2" in fitted.err  # progress bars on stderr
    assert "it/s" not in fitted.out


def test_fit_accepts_an_earlier_run_as_out(fitted, tmp_path):
    earlier = tmp_path / "run"
    shutil.copytree(fitted.run, earlier)
    (earlier / ".stage2.pt.0123456789abcdef0123456789abcdef.tmp").write_bytes(b"")
    check_run_target(earlier)  # no error: the run (and a killed save's leftover) is replaced
    check_run_target(tmp_path / "new" / "run")
    (tmp_path / "empty").mkdir()
    check_run_target(tmp_path / "empty")


@pytest.mark.parametrize(
    ("case", "fragment"),
    [
        ("missing dataset", "missing folder"),
        ("unknown obj_id", "obj_id 7 does not occur in scene_gt.json"),
        ("not a run", "not empty and not a run folder (it holds 'notes.txt')"),
        ("out is a file", "exists and is not a folder"),
        ("cuda unavailable", "cuda is not available"),
        ("bad profile", "invalid choice: 'fast'"),
        ("missing obj_id", "the following arguments are required: --obj-id"),
    ],
)
def test_fit_bad_input(capsys, monkeypatch, dataset, tmp_path, case, fragment):
    out = tmp_path / "run"
    argv = ["fit", "--dataset", dataset, "--obj-id", 1, "--out", out]
    if case == "missing dataset":
        argv[2] = tmp_path / "nope"
    elif case == "unknown obj_id":
        argv[4] = 7
    elif case == "not a run":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    elif case == "out is a file":
        out.write_text("mine")
    elif case == "cuda unavailable":
        monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
        argv += ["--device", "cuda"]
    elif case == "bad profile":
        argv += ["--profile", "fast"]
    else:
        del argv[3:5]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    _fails(capsys, argv, fragment)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


# --------------------------------------------------------------------------------------------
# predict


def test_predict_gt_masks_with_depth_never_reads_scene_gt(predicted, test_only):
    assert not list(test_only.rglob("scene_gt*")) and not (test_only / "models").exists()
    assert len(predicted.predictions) == 3  # one call per test image
    successes = [p for p in predicted.predictions if p.success]
    lines = predicted.results.read_text().splitlines()
    assert lines[0] == HEADER
    assert len(lines) == 1 + len(successes)
    estimates = read_results_csv(predicted.results)
    assert all(e.scene_id == 1 and e.obj_id == 1 for e in estimates)
    assert len({e.im_id for e in estimates}) == len(estimates)
    for estimate, prediction in zip(estimates, successes, strict=True):
        assert estimate.score == prediction.score
        assert estimate.time == prediction.seconds["total"]
        np.testing.assert_allclose(estimate.R, prediction.pose[:3, :3])
        np.testing.assert_allclose(estimate.t, prediction.pose[:3, 3])
    assert f"{len(successes)} of 3 images got a pose (mask gt, depth)" in predicted.out


def test_predict_predicted_masks_on_chosen_scenes(capsys, fitted, test_only, tmp_path):
    results = tmp_path / "results.csv"
    argv = ["predict", "--run", fitted.run, "--dataset", test_only, "--obj-id", "1"]
    assert cli.main([*map(str, argv), "--out", str(results), "--scenes", "1"]) == 0
    out = capsys.readouterr().out
    estimates = read_results_csv(results)
    assert f"{len(estimates)} of 3 images got a pose (mask predicted)" in out
    assert results.read_text().splitlines()[0] == HEADER


def _copy(source: Path, target: Path) -> Path:
    shutil.copytree(source, target)
    return target


PREDICT_CASES = {
    "missing dataset": "missing folder",
    "missing run": "missing folder",
    "empty run folder": "not a run folder (no run.json",
    "corrupted stage2.pt": "cannot read checkpoint",
    "stage1.pt of another version": "does not fit this version's models",
    "malformed run.json": "malformed JSON",
    "bad inference settings in run.json": "inference.matching: unknown field 'colour'",
    "obj_id mismatch": "trained for obj_id 1, not 2",
    "scenes letters": "argument --scenes: must be comma-separated scene ids",
    "scenes empty item": "argument --scenes",
    "scenes empty": "argument --scenes",
    "scene not in split": "scenes 9 do not exist",
    "several masks": "--mask gt needs one object per image",
    "no mask": "000001_*.png: missing file",
    "missing depth": "000002.png: missing file",
    "corrupt rgb": "cannot decode image",
    "out folder missing": "missing folder",
    "out is a folder": "is a folder",
}


@pytest.mark.parametrize(("case", "fragment"), PREDICT_CASES.items(), ids=list(PREDICT_CASES))
def test_predict_bad_input(capsys, fitted, test_only, tmp_path, case, fragment):
    run, data = fitted.run, test_only
    scene = Path("test") / "000001"
    out = tmp_path / "out" / "results.csv"
    out.parent.mkdir()
    extra = []
    if case == "missing dataset":
        data = tmp_path / "nope"
    elif case == "missing run":
        run = tmp_path / "nope"
    elif case == "empty run folder":
        run = tmp_path / "empty"
        run.mkdir()
    elif case == "corrupted stage2.pt":
        run = _copy(fitted.run, tmp_path / "run")
        (run / "stage2.pt").write_bytes(b"not a checkpoint")
    elif case == "stage1.pt of another version":
        run = _copy(fitted.run, tmp_path / "run")
        payload = load_checkpoint(run / "stage1.pt")
        payload["field_state"]["grid"] = payload["field_state"]["grid"][None]  # one more axis
        save_checkpoint(run / "stage1.pt", payload)
    elif case == "malformed run.json":
        run = _copy(fitted.run, tmp_path / "run")
        (run / "run.json").write_text("{")
    elif case == "bad inference settings in run.json":
        run = _copy(fitted.run, tmp_path / "run")
        info = json.loads((run / "run.json").read_text())
        info["inference"]["matching"]["colour"] = 1
        (run / "run.json").write_text(json.dumps(info))
    elif case == "obj_id mismatch":
        extra = ["--obj-id", "2"]
    elif case.startswith("scenes"):
        extra = ["--scenes", {"scenes letters": "1,x", "scenes empty item": "1,,2"}.get(case, "")]
    elif case == "scene not in split":
        extra = ["--scenes", "9"]
    elif case in ("several masks", "no mask", "missing depth", "corrupt rgb"):
        data = _copy(test_only, tmp_path / "data")
        masks = data / scene / "mask_visib"
        if case == "several masks":
            shutil.copy(masks / "000000_000000.png", masks / "000000_000001.png")
        elif case == "no mask":
            (masks / "000001_000000.png").unlink()
        elif case == "missing depth":
            (data / scene / "depth" / "000002.png").unlink()
        else:
            (data / scene / "rgb" / "000002.png").write_bytes(b"\x89PNG broken")
        extra = ["--mask", "gt", "--depth"]
    elif case == "out folder missing":
        out = tmp_path / "missing" / "results.csv"
    else:
        out = out.parent
    # A repeated option takes its last value: the extra --obj-id 2 replaces --obj-id 1.
    argv = ["predict", "--run", run, "--dataset", data, "--obj-id", "1", "--out", out, *extra]
    _fails(capsys, argv, fragment)
    assert not list((tmp_path / "out").iterdir())  # no results file, no temporary file


# --------------------------------------------------------------------------------------------
# evaluate


def _rows(text: str) -> dict[str, list[float]]:
    """The table rows of evaluate's output: name -> [count, ADD, ADD-S, AR_MSSD, AR_MSPD, AR]."""
    rows = {}
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] in ("clean", "occluded", "all") and len(parts) == 7:
            rows[parts[0]] = [float(value) for value in parts[1:]]
    return rows


def test_evaluate_the_predictions(capsys, predicted, dataset):
    args = ["--dataset", str(dataset), "--split", "test", "--results", str(predicted.results)]
    assert cli.main(["evaluate", *args]) == 0
    out = capsys.readouterr().out
    # With the dataset's masks PnP finds poses even for this barely trained model (6 inliers do).
    assert read_results_csv(predicted.results), "expected some poses to evaluate"
    rows = _rows(out)
    assert [rows[name][0] for name in ("clean", "occluded", "all")] == [2, 1, 3]
    assert all(0.0 <= value <= 1.0 for row in rows.values() for value in row[1:])
    assert "AR_MSSD" in out and "AR_MSPD" in out and "VSD is not" in out


def test_evaluate_scores_known_estimates(capsys, dataset, tmp_path):
    """Exact poses for the two clean views, a worse-scored wrong pose too, none for the occluded."""
    frames = {f.im_id: f for f in BopDataset(dataset, "test").frames(obj_id=1)}
    assert [frames[i].visib_fract >= 0.95 for i in range(3)] == [True, True, False]
    estimates = []
    for im_id in (0, 1):
        T = frames[im_id].T_m2c
        estimates.append(PoseEstimate(1, im_id, 1, 10.0, T[:3, :3], T[:3, 3], 0.1))
    wrong = frames[0].T_m2c[:3, 3] + np.array([0.0, 0.0, 80.0])
    estimates.append(PoseEstimate(1, 0, 1, 5.0, frames[0].T_m2c[:3, :3], wrong, 0.1))
    results = tmp_path / "results.csv"
    write_results_csv(results, estimates)
    assert cli.main(["evaluate", "--dataset", str(dataset), "--results", str(results)]) == 0
    rows = _rows(capsys.readouterr().out)
    assert rows["clean"] == [2, 1.0, 1.0, 1.0, 1.0, 1.0]
    assert rows["occluded"] == [1, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert rows["all"] == [3, 0.667, 0.667, 0.667, 0.667, 0.667]


def test_evaluate_an_empty_results_file(capsys, dataset, tmp_path):
    results = tmp_path / "results.csv"
    write_results_csv(results, [])
    assert cli.main(["evaluate", "--dataset", str(dataset), "--results", str(results)]) == 0
    assert "nothing to evaluate" in capsys.readouterr().out


EVALUATE_CASES = {
    "garbage results": "line 1: header must be",
    "missing results": "missing file",
    "missing dataset": "missing folder",
    "unknown obj_id": "no entry for obj_id 5",
    "unknown scene": "scenes 9 do not exist",
    "no models": "models_info.json: missing file",
}


@pytest.mark.parametrize(("case", "fragment"), EVALUATE_CASES.items(), ids=list(EVALUATE_CASES))
def test_evaluate_bad_input(capsys, dataset, tmp_path, case, fragment):
    results, data = tmp_path / "results.csv", dataset
    row = PoseEstimate(1, 0, 1, 1.0, np.eye(3), [0.0, 0.0, 300.0])
    if case == "garbage results":
        results.write_bytes(b"\x00garbage,\nmore")
    elif case == "missing results":
        pass
    elif case == "missing dataset":
        write_results_csv(results, [row])
        data = tmp_path / "nope"
    elif case == "no models":
        write_results_csv(results, [row])
        data = tmp_path / "data"
        shutil.copytree(dataset, data, ignore=shutil.ignore_patterns("models"))
    else:
        changed = {"obj_id": 5} if case == "unknown obj_id" else {"scene_id": 9}
        write_results_csv(results, [dataclasses.replace(row, **changed)])
    _fails(
        capsys, ["evaluate", "--dataset", data, "--split", "test", "--results", results], fragment
    )


# --------------------------------------------------------------------------------------------
# The program


def test_usage_errors_and_help(capsys):
    _fails(capsys, [], "the following arguments are required: COMMAND")
    _fails(capsys, ["train"], "invalid choice: 'train'")
    assert cli.main(["predict", "--help"]) == 0
    assert "--mask" in capsys.readouterr().out


def test_run_json_is_what_makes_a_run(fitted, tmp_path):
    run = _copy(fitted.run, tmp_path / "run")
    info = json.loads((run / "run.json").read_text())
    assert info["format"] == RUN_FORMAT
    (run / "run.json").unlink()
    with pytest.raises(FileProblem, match="not a run folder"):
        read_run_json(run)


def test_python_dash_m_exits_with_the_code_of_main(capsys, monkeypatch, tmp_path):
    results = tmp_path / "r.csv"
    argv = ["evaluate", "--dataset", str(tmp_path), "--results", str(results)]
    monkeypatch.setattr(sys, "argv", ["python -m nerffeat_lite", *argv])
    with pytest.raises(SystemExit) as stop:
        runpy.run_module("nerffeat_lite", run_name="__main__")
    assert stop.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.splitlines() == [f"error: {results}: missing file"]


def test_the_console_script_runs_main():
    from importlib.metadata import entry_points

    [script] = entry_points(group="console_scripts", name="nerffeat-lite")
    assert script.load() is cli.main
