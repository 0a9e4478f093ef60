"""Helpers shared by the benchmarks: ``--set`` overrides, the trained models, the JSON records.

- `add_set_option` / `apply_overrides`: ``--set NAME=VALUE`` overrides of a settings dataclass;
  `add_model_options` / `model_config`: ``--seed`` and Stage2Config overrides of the full profile.
- `trained_run`: an object's run (cached or trained models and the feature cloud).
- `add_json_option` / `save_json`: every benchmark ends by saving the figures it printed as a JSON
  record, to ``--json PATH`` or ``outputs/benchmarks/<group>.<name>.json``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import datetime
import json
import math
import platform
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import torch

from data_synth import make_object
from nerffeat_lite.atomic import atomic_write
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import SeriesConfig, preset
from nerffeat_lite.pipeline import Run, fit
from nerffeat_lite.stage2.config import Stage2Config

REPO_ROOT = Path(__file__).resolve().parents[1]
"""The repository's root folder (the one holding ``benchmarks/``)."""
OUTPUT_DIR = REPO_ROOT / "outputs" / "benchmarks"
"""Where `save_json` writes a record when ``--json`` is not given (outputs/ is git-ignored)."""
RECORD_KEYS = (
    "benchmark",
    "figures",
    "arguments",
    "commit",
    "date",
    "cpu",
    "threads",
    "python",
    "torch",
)
"""The keys of a JSON record, in the order `save_json` writes them."""


# --- ``--set NAME=VALUE`` overrides ---------------------------------------------------------


def add_set_option(parser: argparse.ArgumentParser, settings: type) -> None:
    """Add a repeatable ``--set NAME=VALUE`` option for the fields of ``settings``."""
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a {settings.__name__} field (VALUE is a Python literal); repeatable",
    )


def apply_overrides(settings, assignments: list[str], parser: argparse.ArgumentParser):
    """``settings`` with each ``NAME=VALUE`` applied (printed); a dotted NAME reaches a nested
    settings field (``pnp.refine_error='reprojection'``). An unknown name or a value that is not
    a Python literal stops the script through ``parser.error``."""
    for assignment in assignments:
        name, _, value = assignment.partition("=")
        try:
            parsed = ast.literal_eval(value)
        except (ValueError, SyntaxError) as error:
            parser.error(f"--set {assignment}: {error}")
        settings = _replace(settings, name.split("."), parsed, assignment, parser)
        print(f"override: {name} = {parsed!r}")
    return settings


def _replace(settings, path: list[str], value, assignment: str, parser: argparse.ArgumentParser):
    head = path[0]
    if not dataclasses.is_dataclass(settings) or head not in {
        f.name for f in dataclasses.fields(settings)
    }:
        parser.error(f"--set {assignment}: {type(settings).__name__} has no field {head!r}")
    if len(path) > 1:
        value = _replace(getattr(settings, head), path[1:], value, assignment, parser)
    try:
        return dataclasses.replace(settings, **{head: value})
    except ValueError as error:
        parser.error(f"--set {assignment}: {error}")


def add_model_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--seed S`` and ``--set NAME=VALUE`` (Stage2Config fields): which full-profile models
    a benchmark loads (or trains), as ``benchmarks.targets.stage2 --seed S --set ...`` caches
    them."""
    parser.add_argument("--seed", type=int, default=None, help="the profile's seed if omitted")
    add_set_option(parser, Stage2Config)


def model_config(args: argparse.Namespace, parser: argparse.ArgumentParser) -> SeriesConfig:
    """The full profile with `add_model_options`' seed and Stage2Config overrides applied."""
    config = preset("full")
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    return dataclasses.replace(config, stage2=apply_overrides(config.stage2, args.set, parser))


# --- the trained models -----------------------------------------------------------------------


def trained_run(config: SeriesConfig, name: str) -> tuple[Path, int, Run]:
    """Dataset root, obj_id and the run of the object ``name`` for ``config`` and its seed: the
    cached (or newly trained) models and the feature cloud of the training views
    (`nerffeat_lite.fit` with ``cache=True``, as the notebooks build it)."""
    root = synthetic_dataset(config.data)
    obj_id = make_object(name).obj_id
    return root, obj_id, fit(root, obj_id, config=config, seed=config.seed, cache=True)


# --- JSON records -----------------------------------------------------------------------------


def add_json_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--json PATH``: where `save_json` writes the record."""
    parser.add_argument(
        "--json",
        default=None,
        metavar="PATH",
        help="write the figures' JSON record here (default: "
        "outputs/benchmarks/<group>.<name>.json under the repository root)",
    )


def save_json(name: str, figures: dict[str, Any], args: argparse.Namespace) -> Path:
    """Write one benchmark's JSON record atomically and print its path.

    The record: ``benchmark`` (``name``), ``figures``, ``arguments`` (``vars(args)``), ``commit``
    (`git_commit`), ``date`` (ISO 8601, UTC), ``cpu`` (`cpu_model`), ``threads`` (torch's, now),
    ``python`` and ``torch`` (versions). numpy and torch values become plain numbers and lists,
    tuples lists, and a NaN or infinite float ``null`` (strict JSON).

    Args:
        name: ``"<group>.<name>"`` of the module, e.g. ``"targets.stage1"`` (a leading
            ``"benchmarks."`` is dropped).
        figures: the figures the benchmark printed, JSON-serialisable after the conversions
            above (numbers, not formatted strings).
        args: the parsed arguments; ``args.json`` (`add_json_option`), if set, is the path to
            write, else ``outputs/benchmarks/<name>.json`` under the repository root.

    Returns:
        The path written.
    """
    name = name.removeprefix("benchmarks.")
    record = {
        "benchmark": name,
        "figures": plain(figures),
        "arguments": plain(vars(args)),
        "commit": git_commit(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "cpu": cpu_model(),
        "threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }
    target = getattr(args, "json", None)
    path = Path(target) if target else OUTPUT_DIR / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as file:
        json.dump(record, file, indent=2, allow_nan=False)
        file.write("\n")
    print(f"wrote {path}")
    return path


def plain(value: Any) -> Any:
    """``value`` as plain JSON types: dict keys strings, tuples and sets lists, numpy and torch
    values Python numbers or lists, paths strings, a NaN or infinite float None."""
    if isinstance(value, dict):
        return {str(key): plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [plain(item) for item in value]
    if isinstance(value, np.ndarray | torch.Tensor):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {value!r} ({type(value).__name__})")


def git_commit(root: Path = REPO_ROOT) -> str:
    """``git rev-parse --short HEAD`` of ``root``, with ``-dirty`` where a tracked file differs
    from it or an untracked file is not ignored; ``"unknown"`` outside a git work tree."""
    try:
        commit = _git(root, "rev-parse", "--short", "HEAD")
        dirty = _git(root, "status", "--porcelain") != ""
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}-dirty" if dirty else commit


def _git(root: Path, *arguments: str) -> str:
    return subprocess.run(
        ["git", "-C", str(root), *arguments],
        capture_output=True,
        text=True,
        check=True,
        timeout=30,
    ).stdout.strip()


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, else `platform.processor`, else "unknown"."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as file:
            for line in file:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or "unknown"
