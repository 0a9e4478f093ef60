import dataclasses

import pytest

import nerffeat_lite.config as config_module
from nerffeat_lite.config import PROFILE_ENV, RenderConfig, from_environment, preset
from nerffeat_lite.stage2.config import Stage2Config


def test_presets_differ_only_in_counts_and_share_the_dataset():
    quick, full = preset("quick"), preset("full")
    assert quick.data == full.data
    assert quick.render.n_samples < full.render.n_samples
    assert (quick.profile, full.profile) == ("quick", "full")


def test_profile_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv(PROFILE_ENV, "quick")
    assert from_environment() == preset("quick")
    monkeypatch.delenv(PROFILE_ENV)
    assert from_environment().profile == "full"


def test_unknown_profile_and_bad_values_are_rejected():
    with pytest.raises(ValueError, match="unknown profile 'fast'"):
        preset("fast")
    with pytest.raises(ValueError, match="n_samples"):
        RenderConfig(n_samples=0)


def test_the_full_profile_trains_the_symmetric_objects_three_times_as_long():
    full, quick = preset("full"), preset("quick")
    assert full.symmetry_steps == 3 * full.stage2.steps
    assert quick.symmetry_steps is None  # the quick run keeps its steps
    with pytest.raises(ValueError, match="symmetry_steps"):
        dataclasses.replace(full, symmetry_steps=0)


def test_an_experiment_is_a_one_line_replace():
    config = preset("full")
    changed = dataclasses.replace(config, render=dataclasses.replace(config.render, n_samples=7))
    assert changed.render.n_samples == 7 and config.render.n_samples != 7


@pytest.mark.parametrize("native", [True, False])
def test_full_stage2_runs_at_full_resolution_only_with_native_bfloat16(monkeypatch, native):
    monkeypatch.setattr(config_module, "native_bfloat16", lambda: native)
    full, quick = preset("full").stage2, preset("quick").stage2
    if native:
        settings = (full.unet.stem_stride, full.unet.widths, full.steps, full.mask_dice)
        assert settings == (1, (32, 48, 96), 2400, 1.5) and full.unet.bottleneck_dilation == 4
    else:
        assert full == Stage2Config()
    assert preset("full").stage2_variant == ("full-resolution" if native else "half-resolution")
    assert quick.unet.stem_stride == Stage2Config().unet.stem_stride == 2
    assert quick.unet.bottleneck_dilation == Stage2Config().unet.bottleneck_dilation == 1


def test_the_full_profiles_stage2_variant_can_be_asked_for_by_name():
    half, full = preset("full", stage2="half-resolution"), preset("full", stage2="full-resolution")
    assert half.stage2 == Stage2Config() and half.stage2_variant == "half-resolution"
    assert full.stage2.unet.stem_stride == 1 and full.stage2_variant == "full-resolution"
    assert full.symmetry_steps == 3 * full.stage2.steps
    assert preset("quick").stage2_variant is None
    with pytest.raises(ValueError, match="stage 2 variant must be one of"):
        preset("full", stage2="quarter")
    with pytest.raises(ValueError, match="only the full profile"):
        preset("quick", stage2="half-resolution")
