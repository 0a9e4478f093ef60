import numpy as np
import pytest
import torch

from nerffeat_lite.course.exercise import assert_close, passed


def test_equal_values_pass_and_the_success_line_names_the_exercise(capsys):
    assert_close("weights", torch.tensor([0.25, 0.5]), np.array([0.25, 0.5]))
    passed("01.2", "weights sum to the opacity")
    assert capsys.readouterr().out == "Exercise 01.2 passed: weights sum to the opacity\n"


@pytest.mark.parametrize(
    "got, message",
    [
        ([1.0, 2.0, 3.0], r"weights: shape \(3,\), expected \(2,\)"),
        ([1.0, float("nan")], "NaN or infinity"),
        ([1.0, 2.5], r"most at index \(1,\): 2.5 instead of 2"),
    ],
)
def test_a_wrong_answer_is_named_and_located(got, message):
    with pytest.raises(AssertionError, match=message):
        assert_close("weights", got, [1.0, 2.0])
