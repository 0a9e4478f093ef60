"""Recalls, average recalls and summaries of BOP pose errors against hand-computed cases."""

import numpy as np
import pytest

from nerffeat_lite.evaluation.metrics import PoseErrors
from nerffeat_lite.evaluation.recall import (
    MSPD_THRESHOLDS_PX,
    MSSD_THRESHOLDS,
    average_recall_mspd,
    average_recall_mssd,
    recall_at,
    summarise,
)


def test_recall_counts_errors_strictly_below_thresholds():
    np.testing.assert_array_equal(recall_at([1.0, 2.0, 3.0, np.inf], [2.0, 3.5]), [0.25, 0.75])
    # One error exactly at each threshold: an error at threshold i is correct for thresholds j > i,
    # so the recalls are 0, 0.1, ..., 0.9 and their mean 0.45. 128 mm keeps the division exact.
    assert average_recall_mssd(MSSD_THRESHOLDS * 128.0, 128.0) == pytest.approx(0.45)
    # 1280 px images double the pixel thresholds (r = 1280 / 640).
    assert average_recall_mspd(MSPD_THRESHOLDS_PX * 2.0, 1280) == pytest.approx(0.45)
    assert average_recall_mspd([10.0], 1280) == pytest.approx(0.9)  # below 20, 30, ..., 100 px


def test_summarise_perfect_and_hopeless_sets():
    perfect = summarise([PoseErrors(0.0, 0.0, 0.0, 0.0)] * 3, diameter=100.0, image_width=640)
    assert perfect == {
        "add_recall": 1.0,
        "adds_recall": 1.0,
        "ar_mssd": 1.0,
        "ar_mspd": 1.0,
        "ar": 1.0,
        "count": 3,
    }
    hopeless = [PoseErrors(51.0, 50.5, 50.01, 50.0), PoseErrors.missing()]
    result = summarise(hopeless, diameter=100.0, image_width=640)
    assert [result[k] for k in ("add_recall", "adds_recall", "ar_mssd", "ar_mspd", "ar")] == [
        0.0
    ] * 5
    assert result["count"] == 2
    mixed = summarise([PoseErrors(9.9, 9.9, 0.0, 0.0), PoseErrors(10.0, 5.0, 0.0, 0.0)], 100.0, 640)
    assert (mixed["add_recall"], mixed["adds_recall"]) == (0.5, 1.0)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: recall_at([], [1.0]), "errors"),
        (lambda: recall_at([1.0], [[1.0]]), "thresholds"),
        (lambda: average_recall_mssd([1.0], 0.0), "diameter"),
        (lambda: average_recall_mspd([1.0], -640), "image_width"),
        (lambda: summarise([], 100.0, 640), "errors"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(call, name):
    with pytest.raises(ValueError, match=name):
        call()
