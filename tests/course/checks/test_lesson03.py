"""The exercise checks of notebook 03 pass right answers and reject plausible wrong ones."""

import math

import pytest
import torch

from nerffeat_lite.course.checks import lesson03


def _temperature(queries, positives, negatives, tau):
    positive = (queries * positives).sum(-1, keepdim=True)
    logits = torch.cat([positive, queries @ negatives.T], dim=-1) / tau
    return -torch.log_softmax(logits, dim=-1)[..., 0].mean()


def test_check_temperature_passes_the_right_loss(capsys):
    lesson03.check_temperature(_temperature)
    assert "Exercise 03.1 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    "wrong",
    [
        lambda q, g, z, tau: _temperature(q, g, z, 1.0 / tau),  # multiplies by tau
        lambda q, g, z, tau: _temperature(
            q, g, z, tau**0.5
        ),  # divides the features, not the logits
        lambda q, g, z, tau: (
            -(  # the positive left out of the denominator
                (q * g).sum(-1) / tau - torch.logsumexp(q @ z.T / tau, dim=-1)
            ).mean()
        ),
    ],
    ids=["times-tau", "features-over-tau", "no-positive-in-denominator"],
)
def test_check_temperature_rejects_wrong_losses(wrong):
    with pytest.raises(AssertionError):
        lesson03.check_temperature(wrong)


def test_check_closed_forms_passes_the_right_forms(capsys):
    lesson03.check_closed_forms(
        lambda J, m: math.log1p(J * math.exp(-m)), lambda J, m: math.log(J) - m
    )
    assert "Exercise 03.2 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("series", "paper"),
    [
        (lambda J, m: math.log(J) - m, lambda J, m: math.log(J) - m),  # the printed form twice
        (lambda J, m: math.log1p(J) - m, lambda J, m: math.log(J) - m),  # margin subtracted
        (lambda J, m: math.log1p(J * math.exp(-m)), lambda J, m: math.log1p(J) - m),
    ],
    ids=["printed-form-for-both", "chance-minus-margin", "positive-in-paper-form"],
)
def test_check_closed_forms_rejects_wrong_forms(series, paper):
    with pytest.raises(AssertionError):
        lesson03.check_closed_forms(series, paper)


def _accuracy(query_features, true_points, cloud_features, cloud_points, diameter, threshold=0.1):
    best = (query_features @ cloud_features.T).argmax(dim=1)
    distance = (cloud_points[best] - true_points).norm(dim=-1)
    return float((distance < threshold * diameter).float().mean())


def test_check_correspondence_accuracy_passes_the_right_accuracy(capsys):
    lesson03.check_correspondence_accuracy(_accuracy)
    assert "Exercise 03.3 passed" in capsys.readouterr().out


def _nearest_feature(
    query_features, true_points, cloud_features, cloud_points, diameter, threshold
):
    best = torch.cdist(query_features, cloud_features).argmin(dim=1)
    distance = (cloud_points[best] - true_points).norm(dim=-1)
    return float((distance < threshold * diameter).float().mean())


def _absolute_threshold(
    query_features, true_points, cloud_features, cloud_points, diameter, threshold
):
    return _accuracy(query_features, true_points, cloud_features, cloud_points, 1.0, threshold)


def _fixed_threshold(
    query_features, true_points, cloud_features, cloud_points, diameter, threshold
):
    return _accuracy(query_features, true_points, cloud_features, cloud_points, diameter, 0.1)


@pytest.mark.parametrize(
    "wrong",
    [_nearest_feature, _absolute_threshold, _fixed_threshold],
    ids=["nearest-feature", "absolute-threshold", "ignores-threshold"],
)
def test_check_correspondence_accuracy_rejects_wrong_accuracies(wrong):
    with pytest.raises(AssertionError, match="threshold"):
        lesson03.check_correspondence_accuracy(wrong)


def test_the_nearest_feature_hint_names_the_dot_product():
    with pytest.raises(AssertionError, match="dot product"):
        lesson03.check_correspondence_accuracy(_nearest_feature)
