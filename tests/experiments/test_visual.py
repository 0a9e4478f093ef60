import numpy as np
import pytest
import torch

from nerffeat_lite.experiments.visual import pca_rgb


def test_principal_components_match_numpy():
    generator = torch.Generator().manual_seed(0)
    features = torch.randn(500, 6, generator=generator) * torch.tensor(
        [5.0, 3.0, 2.0, 0.1, 0.1, 0.1]
    )
    rgb, projection = pca_rgb(features)
    _, _, vt = np.linalg.svd(features.numpy() - features.numpy().mean(0), full_matrices=False)
    for k in range(3):
        assert abs(abs(float(projection.components[:, k] @ torch.from_numpy(vt[k]))) - 1) < 1e-4
    assert rgb.shape == (500, 3) and rgb.min() >= 0 and rgb.max() <= 1


def test_a_fitted_projection_colours_other_features_consistently():
    features = torch.randn(100, 4)
    rgb, projection = pca_rgb(features)
    again, same = pca_rgb(features[:10], projection)
    assert same is projection
    torch.testing.assert_close(again, rgb[:10])


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="features"):
        pca_rgb(torch.zeros(10, 2))
