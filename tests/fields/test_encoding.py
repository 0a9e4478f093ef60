import math

import numpy as np
import pytest
import torch

from nerffeat_lite.fields import HarmonicEncoding


def hand_encoding(x, n_harmonics, omega0, include_input):
    """[sin(x_d f_k)]_{d,k} ++ [cos(x_d f_k)]_{d,k} (++ x), f_k = omega0 2^k, written out."""
    sines, cosines = [], []
    for value in x:
        for k in range(n_harmonics):
            sines.append(math.sin(value * omega0 * 2**k))
            cosines.append(math.cos(value * omega0 * 2**k))
    return sines + cosines + (list(x) if include_input else [])


@pytest.mark.parametrize("include_input", [False, True])
def test_encoding_matches_the_formula(include_input):
    points = [[0.3, -0.7, 0.05], [1.0, 0.0, -1.0], [-0.25, 0.5, 0.9]]
    encode = HarmonicEncoding(4, omega0=0.5, include_input=include_input)
    got = encode(torch.tensor(points)).numpy()
    expected = np.array([hand_encoding(p, 4, 0.5, include_input) for p in points])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
    assert got.shape[-1] == encode.output_dim(3)


def test_paper_encoding_has_360_features_and_doubling_frequencies():
    encode = HarmonicEncoding(60, omega0=0.1)
    assert encode.output_dim(3) == 360
    assert encode(torch.zeros(2, 4, 3)).shape == (2, 4, 360)
    assert encode.frequencies[0].item() == pytest.approx(0.1)
    ratios = encode.frequencies[1:] / encode.frequencies[:-1]
    torch.testing.assert_close(ratios, torch.full_like(ratios, 2.0))


def test_zero_harmonics_with_input_is_the_identity():
    x = torch.randn(5, 3)
    torch.testing.assert_close(HarmonicEncoding(0, include_input=True)(x), x)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_harmonics": 0},
        {"n_harmonics": -1, "include_input": True},
        {"n_harmonics": 2, "omega0": 0.0},
    ],
)
def test_bad_arguments_are_rejected(kwargs):
    with pytest.raises(ValueError):
        HarmonicEncoding(**kwargs)


def test_scalar_input_is_rejected():
    with pytest.raises(ValueError, match="shape"):
        HarmonicEncoding(2)(torch.tensor(1.0))
