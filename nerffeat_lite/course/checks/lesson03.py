"""Exercise checks of notebook 03 (stage 2): InfoNCE with a temperature, its closed forms, matching.

Each check runs the learner's function on inputs of its own and compares the result with the
package (`nerffeat_lite.stage2.infonce.info_nce`, `nerffeat_lite.inference.matching.best_matches`)
or with a direct computation of the paper's printed loss.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from nerffeat_lite.course.exercise import passed
from nerffeat_lite.inference.matching import best_matches
from nerffeat_lite.stage2.infonce import info_nce
from nerffeat_lite.stage2.train import chance_loss

__all__ = ["check_closed_forms", "check_correspondence_accuracy", "check_temperature"]

TEMPERATURES = (0.1, 0.5, 1.0, 2.0, 5.0)
"""The temperatures `check_temperature` tries."""


def _toy_batch(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Queries and positives ``(2, 6, 5)``, shared negatives ``(7, 5)``."""
    generator = torch.Generator().manual_seed(seed)
    queries = 2.0 * torch.randn(2, 6, 5, generator=generator)
    positives = 2.0 * torch.randn(2, 6, 5, generator=generator)
    negatives = 2.0 * torch.randn(7, 5, generator=generator)
    return queries, positives, negatives


def check_temperature(info_nce_temperature: Callable) -> None:
    """Check ``info_nce_temperature(queries, positives, negatives, tau)`` (InfoNCE of the logits
    divided by ``tau``, mean over pixels) against ``info_nce(queries / tau, ...)``, and that a lower
    temperature sharpens the loss."""
    queries, positives, negatives = _toy_batch()
    for tau in TEMPERATURES:
        got = float(
            info_nce_temperature(queries.clone(), positives.clone(), negatives.clone(), tau)
        )
        expected = float(info_nce(queries / tau, positives, negatives))
        if not math.isclose(got, expected, rel_tol=1e-5, abs_tol=1e-5):
            hint = (
                "at tau = 1 it must equal info_nce: is the positive one of the candidates in the "
                "denominator, and is the result the mean over pixels?"
                if tau == 1.0
                else "divide every logit (positive and negatives) by tau"
            )
            raise AssertionError(
                f"temperature {tau}: loss {got:.6g}, expected {expected:.6g}; {hint}"
            )
    # A query that ranks its positive first, and one that ranks a negative first.
    key = torch.tensor([[[1.0, 0.0]]])
    others = torch.tensor([[0.0, 1.0], [-1.0, 0.0]])
    right, wrong = torch.tensor([[[1.0, 0.3]]]), torch.tensor([[[0.3, 1.0]]])
    low, high = min(TEMPERATURES), max(TEMPERATURES)
    right_low, right_high = (
        float(info_nce_temperature(right, key, others, t)) for t in (low, high)
    )
    wrong_low, wrong_high = (
        float(info_nce_temperature(wrong, key, others, t)) for t in (low, high)
    )
    if not (right_low < right_high and wrong_low > wrong_high):
        raise AssertionError(
            "a lower temperature must lower the loss of a query that ranks its positive first "
            "and raise it for one that ranks a negative first"
        )
    passed(
        "03.1",
        f"tau {low} vs {high}: {right_low:.3g} vs {right_high:.3g} when the positive ranks "
        f"first, {wrong_low:.3g} vs {wrong_high:.3g} when a negative does",
    )


def _margin_logits(negatives: int, margin: float) -> tuple[torch.Tensor, ...]:
    """Float64 features whose positive logit is ``margin`` and whose ``negatives`` logits are 0."""
    query = torch.tensor([[[margin, 0.0]]], dtype=torch.float64)
    positive = torch.tensor([[[1.0, 0.0]]], dtype=torch.float64)
    negative = torch.tensor([[0.0, 1.0]], dtype=torch.float64).expand(negatives, -1)
    return query, positive, negative


def check_closed_forms(series_form: Callable, paper_form: Callable) -> None:
    """Check ``series_form(J, m)`` (this series' InfoNCE) and ``paper_form(J, m)`` (the paper's
    printed Eq. (6)) for a positive logit ``m`` and ``J`` negative logits equal to 0."""
    for negatives in (1, 7, 512):
        for margin in (0.0, 1.5, 10.0, 40.0):
            query, positive, negative = _margin_logits(negatives, margin)
            expected = float(info_nce(query, positive, negative))
            got = float(series_form(negatives, margin))
            if not math.isclose(got, expected, rel_tol=1e-9, abs_tol=1e-12):
                hint = (
                    "that is the paper's printed form: here the positive is one of the J + 1 "
                    "candidates in the denominator"
                    if math.isclose(got, math.log(negatives) - margin, abs_tol=1e-9)
                    else "write -log(e^m / (e^m + J e^0)) and simplify"
                )
                raise AssertionError(
                    f"series_form({negatives}, {margin}) = {got:.6g}, expected {expected:.6g}; "
                    f"{hint}"
                )
            logits = negative @ query[0, 0]
            printed = float(-(query[0, 0] @ positive[0, 0] - torch.logsumexp(logits, dim=0))) + 0.0
            got = float(paper_form(negatives, margin))
            if not math.isclose(got, printed, rel_tol=1e-9, abs_tol=1e-12):
                raise AssertionError(
                    f"paper_form({negatives}, {margin}) = {got:.6g}, expected {printed:.6g}; "
                    "Eq. (6) sums over the J negatives only in its denominator"
                )
        if not math.isclose(float(series_form(negatives, 0.0)), chance_loss(negatives)):
            raise AssertionError("at margin 0 the loss must be the chance level log(J + 1)")
    passed(
        "03.2",
        f"J = 512: chance {series_form(512, 0.0):.3f}; margin 10: this series "
        f"{series_form(512, 10.0):.3g} (>= 0), the printed form {paper_form(512, 10.0):.3g} "
        "(and falling without bound as the margin grows)",
    )


def _toy_matching(seed: int = 0) -> dict[str, torch.Tensor | float]:
    """A cloud of 300 points in a 100 mm cube with features of lengths 0.3 to 3, and 150 queries:
    noisy copies of the features of some cloud points, whose true 3D points lie 1 mm away."""
    generator = torch.Generator().manual_seed(seed)
    points = 100.0 * torch.rand(300, 3, generator=generator) - 50.0
    directions = torch.nn.functional.normalize(torch.randn(300, 8, generator=generator), dim=-1)
    features = directions * (0.3 + 2.7 * torch.rand(300, 1, generator=generator))
    true = torch.randint(300, (150,), generator=generator)
    queries = features[true] + 0.3 * torch.randn(150, 8, generator=generator)
    truth = points[true] + torch.randn(150, 3, generator=generator)
    return {
        "query_features": queries,
        "true_points": truth,
        "cloud_features": features,
        "cloud_points": points,
        "diameter": 100.0 * math.sqrt(3.0),
    }


def _reference_accuracy(toy: dict, threshold: float) -> float:
    _, best = best_matches(toy["query_features"], toy["cloud_features"].T.contiguous())
    distance = (toy["cloud_points"][best] - toy["true_points"]).norm(dim=-1)
    return float((distance < threshold * toy["diameter"]).float().mean())


def check_correspondence_accuracy(correspondence_accuracy: Callable) -> None:
    """Check ``correspondence_accuracy(query_features, true_points, cloud_features, cloud_points,
    diameter, threshold)`` on toy features against `best_matches` (largest dot product)."""
    toy = _toy_matching()
    for threshold in (0.1, 0.05):
        got = float(
            correspondence_accuracy(
                **{k: v.clone() if torch.is_tensor(v) else v for k, v in toy.items()},
                threshold=threshold,
            )
        )
        expected = _reference_accuracy(toy, threshold)
        if not math.isclose(got, expected, abs_tol=1e-6):
            nearest = torch.cdist(toy["query_features"], toy["cloud_features"]).argmin(dim=1)
            distance = (toy["cloud_points"][nearest] - toy["true_points"]).norm(dim=-1)
            by_distance = float((distance < threshold * toy["diameter"]).float().mean())
            if math.isclose(got, by_distance, abs_tol=1e-6):
                hint = (
                    "match by the largest dot product (the InfoNCE score), not the nearest feature"
                )
            elif got == 0.0:
                hint = "the threshold is in diameters: compare distances with threshold * diameter"
            else:
                hint = "a match is correct when its 3D point lies within threshold * diameter"
            raise AssertionError(
                f"threshold {threshold}: accuracy {got:.4f}, expected {expected:.4f}; {hint}"
            )
    passed("03.3", f"toy accuracy at 0.1 d: {_reference_accuracy(toy, 0.1):.3f}")
