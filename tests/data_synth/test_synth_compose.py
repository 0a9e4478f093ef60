import numpy as np
import pytest

from data_synth.backgrounds import Occluder
from data_synth.compose import compose
from data_synth.renderer import RenderedView


def _view() -> RenderedView:
    mask = np.zeros((6, 8), bool)
    mask[1:5, 2:6] = True
    rgb = np.where(mask[..., None], 0.5, 0.0) * np.ones(3)
    return RenderedView(rgb=rgb, depth=np.where(mask, 400.0, 0.0), mask=mask)


def test_layers_background_object_and_occluder():
    view = _view()
    cover = np.zeros((6, 8), bool)
    cover[:, :3] = True
    occluder = Occluder(mask=cover, rgb=np.full((6, 8, 3), 1.0), depth_mm=350.0)
    frame = compose(view, np.zeros((6, 8, 3)), 650.0, occluder)
    np.testing.assert_array_equal(frame.mask, view.mask)
    np.testing.assert_array_equal(frame.mask_visib, view.mask & ~cover)
    assert frame.rgb.dtype == np.uint8
    assert np.all(frame.rgb[cover] == 255)
    assert np.all(frame.rgb[frame.mask_visib] == 128)
    assert np.all(frame.rgb[~view.mask & ~cover] == 0)
    assert np.all(frame.depth[cover] == 350.0)
    assert np.all(frame.depth[frame.mask_visib] == 400.0)
    assert np.all(frame.depth[~view.mask & ~cover] == 650.0)


def test_background_plane_must_lie_behind_the_object():
    with pytest.raises(ValueError, match="behind the object"):
        compose(_view(), np.zeros((6, 8, 3)), 300.0)


def test_background_shape_is_checked():
    with pytest.raises(ValueError, match="background must have shape"):
        compose(_view(), np.zeros((6, 8)), 650.0)
