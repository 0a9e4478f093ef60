"""``--set NAME=VALUE`` overrides of a settings dataclass, shared by the benchmark scripts."""

import argparse
import ast
import dataclasses

from nerffeat_lite.config import SeriesConfig, preset
from nerffeat_lite.stage2.train import Stage2Config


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
    a benchmark loads (or trains), as `benchmarks/stage2.py --seed S --set ...` caches them."""
    parser.add_argument("--seed", type=int, default=None, help="the profile's seed if omitted")
    add_set_option(parser, Stage2Config)


def model_config(args: argparse.Namespace, parser: argparse.ArgumentParser) -> SeriesConfig:
    """The full profile with `add_model_options`' seed and Stage2Config overrides applied."""
    config = preset("full")
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    return dataclasses.replace(config, stage2=apply_overrides(config.stage2, args.set, parser))
