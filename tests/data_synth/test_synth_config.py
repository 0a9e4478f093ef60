import pytest

from data_synth import OBJECT_NAMES, SynthConfig


def test_defaults():
    config = SynthConfig()
    assert config.objects == OBJECT_NAMES == ("gadget", "brick", "ring")
    assert (config.train_views, config.test_views, config.occluded_test_views) == (60, 60, 20)
    assert (config.width, config.height, config.seed) == (160, 120, 0)
    assert config.views_per_object == 120


def test_objects_list_becomes_a_tuple():
    assert SynthConfig(objects=["ring", "brick"]).objects == ("ring", "brick")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"objects": ()}, "at least one object"),
        ({"objects": "brick"}, "tuple of names"),
        ({"objects": ("brick", "teapot")}, "unknown object.*'teapot'"),
        ({"objects": ("brick", "brick")}, "must not repeat"),
        ({"train_views": 0}, "train_views must be >= 1"),
        ({"test_views": 0}, "test_views must be >= 1"),
        ({"test_views": 5, "occluded_test_views": 6}, "occluded_test_views must lie in"),
        ({"occluded_test_views": -1}, "occluded_test_views must lie in"),
        ({"train_views": 2.5}, "train_views must be an int"),
        ({"seed": True}, "seed must be an int"),
        ({"seed": -1}, "seed must be >= 0"),
        ({"width": 16}, "width must lie in"),
        ({"height": 5000}, "height must lie in"),
        ({"width": 400, "height": 100}, "width/height must lie in"),
    ],
)
def test_invalid_settings_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SynthConfig(**kwargs)


def test_config_is_frozen():
    with pytest.raises(AttributeError):
        SynthConfig().seed = 3
