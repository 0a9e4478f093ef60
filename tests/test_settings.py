"""Settings dataclasses to plain JSON values and back."""

import json

import pytest

from nerffeat_lite.config import preset
from nerffeat_lite.inference.cloud_symmetry import SymmetrySearch
from nerffeat_lite.inference.config import InferenceConfig, RematchConfig, SymmetryConfig
from nerffeat_lite.settings import from_plain, to_plain
from nerffeat_lite.stage2.config import Stage2Config


@pytest.mark.parametrize(
    "settings",
    [
        InferenceConfig(),
        InferenceConfig(
            rematch=RematchConfig(thresholds_px=(8.0, 3.0)),
            symmetry=SymmetryConfig(search=None, hypotheses=2),
        ),
        preset("full").inference,
        preset("full").stage2,
        preset("quick").stage2,
    ],
)
def test_settings_survive_a_json_round_trip(settings):
    plain = json.loads(json.dumps(to_plain(settings)))
    assert from_plain(type(settings), plain) == settings


def test_plain_values_are_json_types():
    plain = to_plain(InferenceConfig())
    assert plain["rematch"]["thresholds_px"] == [3.0, 3.0, 3.0]
    assert isinstance(plain["symmetry"]["search"], dict)
    assert from_plain(SymmetryConfig, {"search": None}).search is None
    assert isinstance(from_plain(SymmetryConfig, {}).search, SymmetrySearch)


def test_unknown_fields_and_bad_values_name_the_field():
    with pytest.raises(ValueError, match=r"inference: unknown field 'nope' of InferenceConfig"):
        from_plain(InferenceConfig, {"nope": 1}, "inference")
    with pytest.raises(ValueError, match=r"inference.rematch: unknown field 'size'"):
        from_plain(InferenceConfig, {"rematch": {"size": 3}}, "inference")
    with pytest.raises(ValueError, match=r"thresholds_px must be a list"):
        from_plain(RematchConfig, {"thresholds_px": 3.0})
    with pytest.raises(ValueError, match="must be a mapping"):
        from_plain(Stage2Config, [1, 2])
