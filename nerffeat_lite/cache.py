"""On-disk cache for datasets and trained artifacts, keyed by configuration and code version.

A key hashes the configuration (as JSON) together with a hash of the source files of the code
that produces the artifact, so a changed setting or changed code never reuses a stale result.
The cache root is ``$NERFFEAT_CACHE`` or ``~/.cache/nerffeat_lite``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from types import ModuleType

import data_synth
from data_synth import SynthConfig, generate_dataset

__all__ = ["cache_key", "cache_root", "code_version", "dataset_fingerprint", "synthetic_dataset"]

CACHE_ENV = "NERFFEAT_CACHE"


def cache_root() -> Path:
    """The cache folder (created on first use)."""
    root = Path(os.environ.get(CACHE_ENV, Path.home() / ".cache" / "nerffeat_lite"))
    root.mkdir(parents=True, exist_ok=True)
    return root


PRESET_FILES = {("nerffeat_lite", "config.py")}
"""Files left out of `code_version`: they hold only presets and gates, and every setting that
changes a result is hashed as a value by the cache keys (the stage configurations, the data), so
retuning a notebook's gate does not throw away trained models."""


def code_version(*packages: ModuleType) -> str:
    """A short hash of every ``.py`` file of the given packages (path and content), except the
    `PRESET_FILES`."""
    digest = hashlib.sha256()
    for package in packages:
        base = Path(package.__file__).parent
        for path in sorted(base.rglob("*.py")):
            relative = str(path.relative_to(base))
            if (package.__name__, relative) in PRESET_FILES:
                continue
            digest.update(relative.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def cache_key(config, *packages: ModuleType) -> str:
    """A short hash of a dataclass configuration and the code version of ``packages``."""
    payload = json.dumps(dataclasses.asdict(config), sort_keys=True, default=str)
    digest = hashlib.sha256(payload.encode())
    digest.update(code_version(*packages).encode())
    return digest.hexdigest()[:12]


def synthetic_dataset(config: SynthConfig, progress: bool = True) -> Path:
    """The BOP folder of a synthetic dataset, generated on the first call for this key.

    Args:
        config: what to generate.
        progress: show a progress bar while generating.

    Returns:
        Path of the dataset root (with ``models/``, ``train/``, ``test/``).
    """
    path = cache_root() / "datasets" / f"synth-{cache_key(config, data_synth)}"
    if not path.is_dir():
        path.parent.mkdir(parents=True, exist_ok=True)
        generate_dataset(path, config, progress=progress)
    return path


def dataset_fingerprint(root: str | Path, split: str) -> str:
    """A short hash of a BOP split's JSON files and its image names and sizes.

    Cheap (no image is decoded) and enough to tell a changed or different dataset at the same path.
    """
    split_dir = Path(root) / split
    digest = hashlib.sha256()
    for path in sorted(split_dir.rglob("*")):
        if path.is_file():
            digest.update(str(path.relative_to(split_dir)).encode())
            if path.suffix == ".json":
                digest.update(path.read_bytes())
            else:
                digest.update(str(path.stat().st_size).encode())
    return digest.hexdigest()[:12]
