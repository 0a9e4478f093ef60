import dataclasses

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
