"""On-disk cache for datasets and trained artifacts, keyed by configuration and code version.

A key hashes the configuration (as JSON) together with a hash of the code that produces the
artifact (the module that makes it and every module it imports), so a changed setting or changed
code never reuses a stale result, while an edit elsewhere keeps it. The code is hashed as its
syntax tree without docstrings, so editing documentation or comments keeps every cached result.
The cache root is ``$NERFFEAT_CACHE`` or ``~/.cache/nerffeat_lite``.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import importlib.util
import json
import os
from pathlib import Path

from data_synth import SynthConfig, generate_dataset

__all__ = [
    "cache_key",
    "cache_root",
    "code_fingerprint",
    "code_version",
    "dataset_fingerprint",
    "source_files",
    "synthetic_dataset",
]

CACHE_ENV = "NERFFEAT_CACHE"


def cache_root() -> Path:
    """The cache folder (created on first use)."""
    root = Path(os.environ.get(CACHE_ENV, Path.home() / ".cache" / "nerffeat_lite"))
    root.mkdir(parents=True, exist_ok=True)
    return root


TRACKED_PACKAGES = ("nerffeat_lite", "data_synth")
"""Packages whose source is followed through imports by `source_files`."""

FACADES = frozenset({"nerffeat_lite"})
"""Packages whose ``__init__`` only re-exports the public API: hashed, but their imports are not
followed, so an artifact made deep in the package does not depend on the whole pipeline."""

PRESET_FILES = {("nerffeat_lite", "config.py")}
"""Files left out of `code_version`: they hold only presets and gates, and every setting that
changes a result is hashed as a value by the cache keys (the stage configurations, the data), so
retuning a notebook's gate does not throw away trained models."""


def _package_dir(top: str) -> Path:
    spec = importlib.util.find_spec(top)
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(f"cannot find the package {top!r}")
    return Path(spec.origin).parent


def _source_file(module: str) -> Path | None:
    """The ``.py`` file of a module of a tracked package, or None (outside, or not a module)."""
    top, *rest = module.split(".")
    if top not in TRACKED_PACKAGES:
        return None
    path = _package_dir(top).joinpath(*rest)
    if (path / "__init__.py").is_file():
        return path / "__init__.py"
    if path.with_suffix(".py").is_file():
        return path.with_suffix(".py")
    return None


def _imported_names(path: Path, module: str) -> frozenset[str]:
    """Every module name an import statement in ``path`` may load, with its parent packages."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    return _imports_in_source(path.read_bytes(), str(path), package)


@functools.lru_cache(maxsize=256)
def _imports_in_source(source: bytes, filename: str, package: str) -> frozenset[str]:
    """`_imported_names` of one source text; memoised on the text, since parsing the package's
    ~60 files took ~0.3 s per `code_version` call, and a notebook makes several."""
    names = set()
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = importlib.util.resolve_name("." * node.level + base, package)
            names.add(base)
            # ``from package import name``: name may be a submodule.
            names.update(f"{base}.{alias.name}" for alias in node.names)
    parents = {name.rsplit(".", k)[0] for name in names for k in range(1, name.count(".") + 1)}
    return frozenset(names | parents)


def source_files(*modules: str) -> list[tuple[str, Path]]:
    """The source files of ``modules`` and of every tracked module they import, transitively.

    Imports are read from the source (`ast`, also those inside functions), so nothing is
    executed. Importing ``a.b.c`` counts ``a/__init__.py`` and ``a/b/__init__.py`` too.

    Args:
        modules: dotted module names in `TRACKED_PACKAGES`, e.g. ``"nerffeat_lite.stage1.train"``.

    Returns:
        ``(module name, path)`` pairs sorted by name.
    """
    found: dict[str, Path] = {}
    pending = list(modules)
    for name in modules:
        if _source_file(name) is None:
            raise ModuleNotFoundError(f"{name!r} is not a module of {', '.join(TRACKED_PACKAGES)}")
    while pending:
        name = pending.pop()
        path = _source_file(name)
        if name in found or path is None:
            continue
        found[name] = path
        if name not in FACADES:
            pending.extend(_imported_names(path, name) - found.keys())
    return sorted(found.items())


def _without_docstrings(tree: ast.Module) -> ast.Module:
    """``tree`` with the docstring of the module and of every class and function removed."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            first = node.body[0] if node.body else None
            value = first.value if isinstance(first, ast.Expr) else None
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                node.body = node.body[1:] or [ast.Pass()]
    return tree


@functools.lru_cache(maxsize=256)
def code_fingerprint(source: bytes, filename: str = "<source>") -> str:
    """A hash of a Python source's syntax tree without docstrings, comments or layout.

    Two sources that differ only in docstrings, comments, blank lines or formatting get the same
    fingerprint; any change to what the code does changes it.
    """
    tree = _without_docstrings(ast.parse(source, filename=filename))
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


def code_version(*modules: str) -> str:
    """A short hash of the code of ``modules`` and of everything they import (`source_files`),
    each file by its `code_fingerprint`, except the `PRESET_FILES`: editing a module that an
    artifact's code does not import (say, inference when the artifact is a stage-1 model), or
    only the documentation of one it does import, keeps the cached artifact."""
    digest = hashlib.sha256()
    for name, path in source_files(*modules):
        top = name.partition(".")[0]
        relative = str(path.relative_to(_package_dir(top)))
        if (top, relative) in PRESET_FILES:
            continue
        digest.update(f"{top}/{relative}".encode())
        digest.update(code_fingerprint(path.read_bytes(), str(path)).encode())
    return digest.hexdigest()[:12]


def cache_key(config, *modules: str) -> str:
    """A short hash of a dataclass configuration and the code version of ``modules``."""
    payload = json.dumps(dataclasses.asdict(config), sort_keys=True, default=str)
    digest = hashlib.sha256(payload.encode())
    digest.update(code_version(*modules).encode())
    return digest.hexdigest()[:12]


def synthetic_dataset(config: SynthConfig, progress: bool = True) -> Path:
    """The BOP folder of a synthetic dataset, generated on the first call for this key.

    Args:
        config: what to generate.
        progress: show a progress bar while generating.

    Returns:
        Path of the dataset root (with ``models/``, ``train/``, ``test/``).
    """
    key = cache_key(config, "data_synth")
    path = cache_root() / "datasets" / f"synth-{key}"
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
