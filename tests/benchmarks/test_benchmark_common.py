"""benchmarks.common (the JSON records, the ``--set`` overrides) and every benchmark's ``--help``.

Nothing here trains or times anything: the benchmarks themselves run by hand (benchmarks/README.md).
"""

import argparse
import ast
import dataclasses
import datetime
import importlib
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from benchmarks import common
from nerffeat_lite.config import preset

ROOT = Path(__file__).resolve().parents[2]
GROUPS = ("targets", "speed", "diagnostics")
MODULES = sorted(
    f"{group}.{path.stem}"
    for group in GROUPS
    for path in (ROOT / "benchmarks" / group).glob("*.py")
    if path.name != "__init__.py"
)


def test_the_groups_hold_benchmarks():
    assert {module.split(".")[0] for module in MODULES} == set(GROUPS)


def test_save_json_writes_the_record_and_the_figures_round_trip(tmp_path, capsys):
    figures = {
        "objects": {"gadget": {"psnr": 30.38, "iou": 0.972, "steps": 900}},
        "rows": [{"method": "sqpnp", "success": 1.0, "local_optimisation": False}],
        "ratio": None,
    }
    path = tmp_path / "sub" / "record.json"
    args = argparse.Namespace(objects=["gadget"], threads=2, json=str(path))
    written = common.save_json("targets.stage1", figures, args)
    assert written == path
    assert f"wrote {path}" in capsys.readouterr().out
    record = json.loads(path.read_text(encoding="utf-8"))
    assert list(record) == list(common.RECORD_KEYS)
    assert set(record) == {
        "benchmark",
        "figures",
        "arguments",
        "commit",
        "date",
        "cpu",
        "threads",
        "python",
        "torch",
    }
    assert record["benchmark"] == "targets.stage1"
    assert record["figures"] == figures
    assert record["arguments"] == {"objects": ["gadget"], "threads": 2, "json": str(path)}
    date = datetime.datetime.fromisoformat(record["date"])
    assert date.utcoffset() == datetime.timedelta(0)
    assert record["threads"] == torch.get_num_threads()
    assert record["torch"] == torch.__version__
    assert record["python"] == ".".join(map(str, sys.version_info[:3]))
    assert isinstance(record["cpu"], str) and record["cpu"]
    assert isinstance(record["commit"], str) and record["commit"]
    assert not list(path.parent.glob(".*.tmp"))  # the atomic write left no temporary file


def test_save_json_defaults_to_outputs_benchmarks(tmp_path, monkeypatch):
    monkeypatch.setattr(common, "OUTPUT_DIR", tmp_path / "outputs" / "benchmarks")
    written = common.save_json("benchmarks.speed.pnp", {"rows": []}, argparse.Namespace(json=None))
    assert written == tmp_path / "outputs" / "benchmarks" / "speed.pnp.json"
    assert json.loads(written.read_text(encoding="utf-8"))["benchmark"] == "speed.pnp"


def test_save_json_makes_numpy_and_torch_values_plain(tmp_path):
    figures = {
        "float32": np.float32(0.5),
        "int64": np.int64(3),
        "bool": np.bool_(True),
        "array": np.array([[1.0, 2.0]]),
        "tensor": torch.tensor([1, 2]),
        "tuple": (16, 32),
        "nan": float("nan"),
        "inf": np.float64(np.inf),
        0.25: "a float key",
    }
    path = tmp_path / "record.json"
    common.save_json("speed.matching", figures, argparse.Namespace(json=str(path)))
    assert json.loads(path.read_text(encoding="utf-8"))["figures"] == {
        "float32": 0.5,
        "int64": 3,
        "bool": True,
        "array": [[1.0, 2.0]],
        "tensor": [1, 2],
        "tuple": [16, 32],
        "nan": None,
        "inf": None,
        "0.25": "a float key",
    }


def test_save_json_rejects_what_json_cannot_hold(tmp_path, monkeypatch):
    monkeypatch.setattr(common, "OUTPUT_DIR", tmp_path)
    with pytest.raises(TypeError, match="not JSON-serialisable"):
        common.save_json("speed.pnp", {"x": object()}, argparse.Namespace(json=None))


def test_commit_is_unknown_outside_git(tmp_path):
    assert common.git_commit(tmp_path) == "unknown"


@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="not a git checkout")
def test_commit_inside_git():
    assert re.fullmatch(r"[0-9a-f]{4,40}(-dirty)?", common.git_commit())


def test_overrides_reach_a_nested_field(capsys):
    settings = preset("quick").inference
    parser = argparse.ArgumentParser()
    common.add_set_option(parser, type(settings))
    args = parser.parse_args(["--set", "pnp.iterations=5"])
    changed = common.apply_overrides(settings, args.set, parser)
    assert changed.pnp.iterations == 5
    assert changed == dataclasses.replace(
        settings, pnp=dataclasses.replace(settings.pnp, iterations=5)
    )
    assert "override: pnp.iterations = 5" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ("no_such_setting=1", "has no field 'no_such_setting'"),
        ("pnp.no_such_setting=1", "has no field 'no_such_setting'"),
        ("pnp.iterations=five", "--set pnp.iterations=five"),
    ],
    ids=["unknown", "unknown-nested", "not-a-literal"],
)
def test_overrides_reject_an_unknown_name_or_a_bad_value(assignment, message, capsys):
    settings = preset("quick").inference
    parser = argparse.ArgumentParser()
    with pytest.raises(SystemExit) as stop:
        common.apply_overrides(settings, [assignment], parser)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err


def test_model_options_give_the_full_profile_with_seed_and_stage2_overrides():
    parser = argparse.ArgumentParser()
    common.add_model_options(parser)
    args = parser.parse_args(["--seed", "3", "--set", "steps=7"])
    config = common.model_config(args, parser)
    full = preset("full")
    assert config.profile == full.profile
    assert config.seed == 3
    assert config.stage2 == dataclasses.replace(full.stage2, steps=7)


@pytest.mark.parametrize("module", MODULES)
def test_docstring_gives_the_usage_and_the_record_is_named_after_the_module(module):
    source = (ROOT / "benchmarks" / Path(*module.split("."))).with_suffix(".py")
    text = source.read_text(encoding="utf-8")
    docstring = ast.get_docstring(ast.parse(text))
    assert docstring, f"{module} has no module docstring"
    head = docstring.splitlines()[:4]
    assert any(
        line.startswith(f"Usage: .venv/bin/python -m benchmarks.{module}") for line in head
    ), head
    assert re.search(rf'save_json\(\s*"{re.escape(module)}"', text), "save_json under another name"


@pytest.mark.parametrize("module", MODULES)
def test_module_imports_and_its_help_exits_0(module, monkeypatch, capsys):
    benchmark = importlib.import_module(f"benchmarks.{module}")
    monkeypatch.setattr(sys, "argv", [f"benchmarks.{module}", "--help"])
    with pytest.raises(SystemExit) as stop:
        benchmark.main()
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "usage:" in out
    assert "--json" in out
