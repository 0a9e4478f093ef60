import math

import pytest
import torch

from nerffeat_lite.fields import ConstantBox
from nerffeat_lite.fields.featured import FeaturedField
from nerffeat_lite.fields.siren import SirenField


def test_matches_a_hand_written_sine_network():
    torch.manual_seed(0)
    field = SirenField(feature_dim=4, width=8, hidden_layers=2, omega0=30.0)
    x = torch.rand(10, 3) * 2 - 1
    h = torch.sin(30.0 * (x @ field.hidden[0].weight.T + field.hidden[0].bias))
    h = torch.sin(30.0 * (h @ field.hidden[1].weight.T + field.hidden[1].bias))
    torch.testing.assert_close(field(x), h @ field.output.weight.T + field.output.bias)


def test_initialisation_follows_siren():
    torch.manual_seed(0)
    field = SirenField(width=256)
    assert field.hidden[0].weight.abs().max() <= 1.0 / 3
    assert field.hidden[1].weight.abs().max() <= math.sqrt(6.0 / 256) / 30.0
    # Hidden activations of a SIREN are arcsine-distributed: std close to 1/sqrt(2).
    x = torch.rand(4096, 3) * 2 - 1
    with torch.no_grad():
        h = torch.sin(30.0 * field.hidden[0](x))
        h = torch.sin(30.0 * field.hidden[1](h))
    assert float(h.std()) == pytest.approx(2**-0.5, abs=0.08)


def test_output_channels_start_with_unit_mean_square():
    # U(-a, a) with a = sqrt(6 / n) has variance 2 / n; over n inputs of mean square about 1/2
    # each output channel has a mean square of about 1 (the output layer is not divided by
    # omega0, which would make it 1 / omega0**2).
    torch.manual_seed(0)
    field = SirenField(feature_dim=12, width=256, omega0=10.0)
    assert field.output.weight.abs().max() <= math.sqrt(6.0 / 256)
    with torch.no_grad():
        features = field(torch.rand(8192, 3) * 2 - 1)
    assert float(features.square().mean()) == pytest.approx(1.0, rel=0.3)


def test_featured_field_keeps_geometry_and_adds_features():
    box = ConstantBox(2.0, (-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))
    features = SirenField(feature_dim=5, width=8)
    points, directions = (
        torch.rand(4, 6, 3),
        torch.nn.functional.normalize(torch.rand(4, 6, 3), dim=-1),
    )
    out = FeaturedField(box, features)(points, directions)
    torch.testing.assert_close(out.density, box(points, directions).density)
    torch.testing.assert_close(out.feature, features(points))


def test_bad_points_are_named():
    with pytest.raises(ValueError, match="points"):
        SirenField()(torch.zeros(4, 2))
