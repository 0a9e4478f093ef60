"""Both learned fields can overfit renders of an analytic sphere in 200 Adam steps."""

import time

import pytest
import torch

from nerffeat_lite.fields import GridField, NerfMLPField, SoftSphere
from nerffeat_lite.rendering.volume import render_rays

STEPS = 200


def fit(field, optimiser, rays):
    with torch.no_grad():
        target = render_rays(SoftSphere(radius=0.6), rays.origins, rays.directions, rays.samples)

    def loss_now():
        out = render_rays(field, rays.origins, rays.directions, rays.samples)
        colour = (out.colour - target.colour).square().mean()
        return colour + (out.silhouette - target.silhouette).square().mean()

    losses = []
    for _ in range(STEPS):
        optimiser.zero_grad()
        loss = loss_now()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    with torch.no_grad():
        losses.append(loss_now().item())
    return losses


def make_grid():
    field = GridField(resolution=16, appearance_channels=4, head_width=16)
    return field, torch.optim.Adam(field.parameter_groups(0.1, 5e-3))


def make_mlp():
    field = NerfMLPField(n_harmonics=4, omega0=1.0, width=32, initial_silhouette=0.1)
    return field, torch.optim.Adam(field.parameters(), lr=5e-3)


@pytest.mark.parametrize("make", [make_grid, make_mlp], ids=["grid", "mlp"])
def test_field_overfits_a_sphere(cube_rays, make):
    torch.manual_seed(0)
    field, optimiser = make()
    rays = cube_rays(128, 16, spread=0.9)  # some rays miss the sphere
    start = time.perf_counter()
    losses = fit(field, optimiser, rays)
    print(f"{losses[0]:.4g} -> {losses[-1]:.4g} in {time.perf_counter() - start:.2f} s")
    assert losses[-1] < losses[0] / 100
