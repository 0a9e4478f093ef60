"""Rays through the [-1, 1]^3 cube for the field tests, reaching the tests as a fixture.

The tests run single-threaded: their tensors are small, and with two OpenMP threads on a 2-core
machine that another process also uses, the fitting tests took 20-80x longer (measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import torch

from nerffeat_lite.rendering.sampling import RaySamples, ray_box_intersection, stratified_samples

CUBE = (-torch.ones(3), torch.ones(3))


@dataclass
class CubeRays:
    """Unit-direction rays from a sphere of radius 3 through points in ``[-spread, spread]^3``.

    Attributes:
        origins: ``(N, 3)``.
        directions: ``(N, 3)`` unit vectors.
        samples: bin-centre samples between the cube's entry and exit, ``(N, S)``.
        chord: ``(N,)`` length of each ray inside the cube.
    """

    origins: torch.Tensor
    directions: torch.Tensor
    samples: RaySamples
    chord: torch.Tensor


def make_cube_rays(count: int, n_samples: int, seed: int = 0, spread: float = 0.25) -> CubeRays:
    generator = torch.Generator().manual_seed(seed)
    origins = torch.randn(count, 3, generator=generator)
    origins = 3.0 * origins / origins.norm(dim=-1, keepdim=True)
    targets = spread * (2 * torch.rand(count, 3, generator=generator) - 1)
    directions = targets - origins
    directions = directions / directions.norm(dim=-1, keepdim=True)
    near, far, hit = ray_box_intersection(origins, directions, *CUBE)
    assert hit.all()
    samples = stratified_samples(near, far, n_samples, jitter=False)
    return CubeRays(origins, directions, samples, far - near)


@pytest.fixture(autouse=True)
def single_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def cube_rays():
    """``cube_rays(count, n_samples, seed=0, spread=0.25) -> CubeRays``."""
    return make_cube_rays
