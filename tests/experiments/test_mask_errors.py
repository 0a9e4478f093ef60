import cv2
import numpy as np
import pytest

from nerffeat_lite.experiments.mask_errors import degrade_mask


def _disc_mask(radius=12, size=48):
    v, u = np.mgrid[:size, :size]
    return (u - size / 2) ** 2 + (v - size / 2) ** 2 <= radius**2


def _distance_inside(mask):
    return cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)


def test_erosion_removes_exactly_the_rim():
    mask = _disc_mask()
    eroded = degrade_mask(mask, "eroded", radius=2)
    assert not (eroded & ~mask).any()
    depth = _distance_inside(mask)
    assert eroded[depth > 3.5].all()  # interior kept
    assert not eroded[(depth > 0) & (depth <= 1.5)].any()  # rim gone
    # A disc of radius 12 eroded by 2 is a disc of radius ~10.
    assert abs(eroded.sum() - np.pi * 10**2) < 0.08 * np.pi * 10**2


def test_dilation_grows_by_the_radius():
    mask = _disc_mask()
    dilated = degrade_mask(mask, "dilated", radius=2)
    assert dilated[mask].all()
    outside = _distance_inside(~mask)
    assert dilated[(outside > 0) & (outside <= 1.5)].all()
    assert not dilated[outside > 2.5].any()


def test_holes_remove_the_requested_fraction_inside_only():
    mask = _disc_mask(radius=16, size=64)
    holed = degrade_mask(mask, "holes", radius=2, hole_fraction=0.2, seed=3)
    assert not (holed & ~mask).any()
    removed = 1 - holed.sum() / mask.sum()
    assert 0.2 <= removed < 0.26  # the last disc may overshoot by at most its area
    # Holes, not a shrunk outline: some removed pixels lie deep inside the mask.
    assert (mask & ~holed)[_distance_inside(mask) > 5].any()
    assert np.array_equal(holed, degrade_mask(mask, "holes", radius=2, hole_fraction=0.2, seed=3))
    assert not np.array_equal(holed, degrade_mask(mask, "holes", 2, 0.2, seed=4))


def test_erosion_of_a_thin_mask_keeps_one_pixel():
    mask = np.zeros((10, 10), bool)
    mask[5, 2:8] = True
    assert degrade_mask(mask, "eroded", radius=2).sum() == 1


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"kind": "blurred"}, "unknown mask error"),
        ({"kind": "eroded", "radius": 0}, "radius"),
        ({"kind": "holes", "hole_fraction": 1.0}, "hole_fraction"),
    ],
)
def test_bad_arguments(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        degrade_mask(_disc_mask(), **kwargs)
    with pytest.raises(ValueError, match="bool"):
        degrade_mask(_disc_mask().astype(np.uint8), "eroded")
