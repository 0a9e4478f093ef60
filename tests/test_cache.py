import dataclasses

import pytest

from data_synth import SynthConfig
from nerffeat_lite import cache
from nerffeat_lite.cache import cache_key, code_fingerprint, code_version, source_files


def test_changed_configuration_changes_the_key():
    config = SynthConfig()
    assert cache_key(config, "data_synth") == cache_key(SynthConfig(), "data_synth")
    assert cache_key(config, "data_synth") != cache_key(
        dataclasses.replace(config, seed=1), "data_synth"
    )


def test_code_version_depends_on_the_modules_hashed():
    assert code_version("data_synth") != code_version("nerffeat_lite.stage1.artifacts")
    assert code_version("data_synth") == code_version("data_synth")


def test_stage1_code_is_followed_through_imports_but_inference_is_not():
    names = {name for name, _ in source_files("nerffeat_lite.stage1.artifacts")}
    expected = {
        "nerffeat_lite.stage1.train",
        "nerffeat_lite.fields.grid",
        "nerffeat_lite.bop.reader",
    }
    assert expected <= names
    assert "nerffeat_lite.inference.estimator" not in names
    assert "nerffeat_lite.inference.estimator" in {
        n for n, _ in source_files("nerffeat_lite.experiments.ablation")
    }


def test_unknown_module_is_refused():
    with pytest.raises(ModuleNotFoundError, match="nerffeat_lite.nope"):
        code_version("nerffeat_lite.nope")


@pytest.fixture
def fake_package(tmp_path, monkeypatch):
    """A package ``nerffeat_lite`` in tmp_path that `cache` resolves instead of the real one."""
    package = tmp_path / "nerffeat_lite"
    (package / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "",
        "config.py": "GATE = 0.5\n",
        "stage.py": "import math\nfrom nerffeat_lite.sub import helper\nSTEPS = 10\n",
        "sub/__init__.py": "",
        "sub/helper.py": "def f():\n    from .deep import g\n    return g\n",
        "sub/deep.py": "from ..config import GATE\n",
        "other.py": "X = 1\n",
    }
    for name, text in files.items():
        (package / name).write_text(text)
    monkeypatch.setattr(cache, "_package_dir", lambda top: tmp_path / top)
    return package


def test_imports_are_followed_transitively_and_relatively(fake_package):
    names = [name for name, _ in source_files("nerffeat_lite.stage")]
    assert names == [
        "nerffeat_lite",
        "nerffeat_lite.config",
        "nerffeat_lite.stage",
        "nerffeat_lite.sub",
        "nerffeat_lite.sub.deep",
        "nerffeat_lite.sub.helper",
    ]


def test_code_version_follows_imported_code_but_not_the_preset_file(fake_package):
    before = code_version("nerffeat_lite.stage")
    (fake_package / "other.py").write_text("X = 2\n")
    assert code_version("nerffeat_lite.stage") == before  # not imported by stage
    (fake_package / "config.py").write_text("GATE = 0.6\n")
    assert code_version("nerffeat_lite.stage") == before  # presets and gates: values are hashed
    (fake_package / "sub" / "deep.py").write_text("from ..config import GATE\nLIMIT = GATE\n")
    assert code_version("nerffeat_lite.stage") != before


def test_documentation_edits_keep_the_code_version(fake_package):
    (fake_package / "stage.py").write_text(
        "import math\nfrom nerffeat_lite.sub import helper\n\n\nclass Steps:\n"
        "    def count(self):\n        return 10\n"
    )
    before = code_version("nerffeat_lite.stage")
    (fake_package / "stage.py").write_text(
        '"""The stage."""\n\nimport math  # for later\n\n'
        "from nerffeat_lite.sub import helper\n\n\nclass Steps:\n"
        '    """How many steps."""\n\n    def count(self):\n'
        '        """Ten, as measured."""\n        # a comment\n        return 10\n'
    )
    assert code_version("nerffeat_lite.stage") == before
    (fake_package / "sub" / "helper.py").write_text(
        'def f():\n    """Returns g."""\n    from .deep import g\n\n    return g  # g\n'
    )
    assert code_version("nerffeat_lite.stage") == before


def test_code_edits_change_the_code_version(fake_package):
    before = code_version("nerffeat_lite.stage")
    (fake_package / "stage.py").write_text(
        "import math\nfrom nerffeat_lite.sub import helper\nSTEPS = 11\n"
    )
    after_value = code_version("nerffeat_lite.stage")
    assert after_value != before
    (fake_package / "sub" / "helper.py").write_text(
        "def f():\n    from .deep import g\n    return g, 1\n"
    )
    assert code_version("nerffeat_lite.stage") != after_value


def test_a_string_that_is_not_a_docstring_is_code():
    plain = code_fingerprint(b"def f():\n    x = 1\n    'note'\n    return x\n")
    edited = code_fingerprint(b"def f():\n    x = 1\n    'other'\n    return x\n")
    assert plain != edited
    assert code_fingerprint(b"def f():\n    'doc'\n") == code_fingerprint(b"def f():\n    pass\n")
