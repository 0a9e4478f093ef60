"""``--set NAME=VALUE`` overrides of a settings dataclass, shared by the benchmark scripts."""

import argparse
import ast
import dataclasses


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
    """``settings`` with each ``NAME=VALUE`` applied (printed); an unknown name or a value that
    is not a Python literal stops the script through ``parser.error``."""
    names = {f.name for f in dataclasses.fields(settings)}
    for assignment in assignments:
        name, _, value = assignment.partition("=")
        if name not in names:
            parser.error(f"--set {assignment}: {type(settings).__name__} has no field {name!r}")
        try:
            settings = dataclasses.replace(settings, **{name: ast.literal_eval(value)})
        except (ValueError, SyntaxError) as error:
            parser.error(f"--set {assignment}: {error}")
        print(f"override: {name} = {getattr(settings, name)!r}")
    return settings
