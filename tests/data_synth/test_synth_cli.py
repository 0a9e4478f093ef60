import json
import subprocess
import sys
from pathlib import Path

import pytest

from data_synth.__main__ import main

REPO = Path(__file__).parents[2]
TINY = ["--objects", "brick", "--size", "48x36", "--train-views", "1"]


def _fails_with(capsys, argv: list[str], fragment: str) -> None:
    with pytest.raises(SystemExit) as raised:
        main(argv)
    assert raised.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert fragment in lines[0]


def _test_visib_fractions(out: Path) -> list[float]:
    info = json.loads((out / "test" / "000002" / "scene_gt_info.json").read_text())
    return [entries[0]["visib_fract"] for entries in info.values()]


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--objects", "teapot"], "invalid choice: 'teapot'"),
        (["--size", "160by120"], "size must look like 160x120"),
        (["--size", "8x6"], "width must lie in"),
        (["--test-views", "2", "--occluded-test-views", "3"], "occluded_test_views must lie in"),
        (["--seed", "abc"], "invalid int value"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_code_2(capsys, tmp_path, extra, fragment):
    _fails_with(capsys, ["--out", str(tmp_path / "ds"), *extra], fragment)
    assert not (tmp_path / "ds").exists()


def test_missing_out_is_an_error(capsys):
    _fails_with(capsys, [], "--out")


def test_existing_output_is_refused_without_overwrite(capsys, tmp_path):
    out = tmp_path / "ds"
    assert main(["--out", str(out), *TINY, "--test-views", "1", "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out} in ")
    _fails_with(capsys, ["--out", str(out), *TINY, "--test-views", "1"], "already exists")


def test_occluded_views_default_to_a_third_of_the_test_views(tmp_path):
    out = tmp_path / "ds"
    assert main(["--out", str(out), *TINY, "--test-views", "3", "--no-progress"]) == 0
    fractions = _test_visib_fractions(out)
    assert fractions[:2] == [1.0, 1.0] and 0.5 <= fractions[2] <= 0.7


def test_module_runs_end_to_end_and_reports(tmp_path):
    out = tmp_path / "ds"
    argv = [sys.executable, "-m", "data_synth", "--out", str(out), *TINY, "--test-views", "1"]
    result = subprocess.run(
        argv + ["--occluded-test-views", "1"], capture_output=True, text=True, cwd=REPO
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"wrote {out} in ") and result.stdout.strip().endswith(" s")
    assert 0.5 <= _test_visib_fractions(out)[0] <= 0.7


def test_module_error_has_no_traceback(tmp_path):
    argv = [sys.executable, "-m", "data_synth", "--out", str(tmp_path / "x"), "--size", "1x"]
    result = subprocess.run(argv, capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
