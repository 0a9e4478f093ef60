import json

import pytest

from nerffeat_lite.experiments.report import OUTPUT_ENV, record_metrics


def test_metrics_are_written_only_when_the_runner_asks(tmp_path, monkeypatch):
    monkeypatch.delenv(OUTPUT_ENV, raising=False)
    record_metrics("nb", {"a": 1.0})
    assert not any(tmp_path.iterdir())
    monkeypatch.setenv(OUTPUT_ENV, str(tmp_path))
    assert record_metrics("nb", {"a": 1.5, "b": 2}) == {"a": 1.5, "b": 2}
    assert json.loads((tmp_path / "metrics" / "nb.json").read_text()) == {"a": 1.5, "b": 2}


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "1.0", None])
def test_non_finite_or_non_numeric_metrics_are_rejected(value):
    with pytest.raises(ValueError, match="finite number"):
        record_metrics("nb", {"x": value})
