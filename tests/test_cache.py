import dataclasses
import types

import data_synth
import nerffeat_lite
from data_synth import SynthConfig
from nerffeat_lite.cache import cache_key, code_version


def test_changed_configuration_changes_the_key():
    config = SynthConfig()
    assert cache_key(config, data_synth) == cache_key(SynthConfig(), data_synth)
    assert cache_key(config, data_synth) != cache_key(
        dataclasses.replace(config, seed=1), data_synth
    )


def test_code_version_depends_on_the_packages_hashed():
    assert code_version(data_synth) != code_version(nerffeat_lite)
    assert code_version(data_synth) == code_version(data_synth)


def test_code_version_follows_code_but_not_the_preset_file(tmp_path):
    package_dir = tmp_path / "nerffeat_lite"
    package_dir.mkdir()
    (package_dir / "__init__.py").write_text("")
    (package_dir / "config.py").write_text("GATE = 0.5\n")
    (package_dir / "stage.py").write_text("STEPS = 10\n")
    fake = types.ModuleType("nerffeat_lite")
    fake.__file__ = str(package_dir / "__init__.py")
    before = code_version(fake)
    (package_dir / "config.py").write_text("GATE = 0.6\n")
    assert code_version(fake) == before  # presets and gates: their values are hashed instead
    (package_dir / "stage.py").write_text("STEPS = 11\n")
    assert code_version(fake) != before
