"""Frozen settings dataclasses to and from plain JSON values (nested dataclasses, tuples).

`to_plain` turns a settings object into dicts, lists and numbers; `from_plain` rebuilds it from
its class's type hints, so a run folder or a checkpoint records its settings as readable JSON.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing

__all__ = ["from_plain", "to_plain"]


def to_plain(settings) -> dict:
    """A dataclass instance as nested dicts and lists (tuples become lists)."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple | list):
            return [plain(item) for item in value]
        return value

    return plain(settings)


@functools.cache
def _hints(cls: type) -> dict:
    return typing.get_type_hints(cls)


def _convert(kind, value, where: str):
    """``value`` converted to the annotation ``kind`` (dataclasses, tuples, optional values)."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(kind)
        if value is None and type(None) in options:
            return None
        for option in options:
            if option is not type(None) and (
                dataclasses.is_dataclass(option) or typing.get_origin(option) is tuple
            ):
                return _convert(option, value, where)
        return value
    if dataclasses.is_dataclass(kind):
        return from_plain(kind, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ValueError(f"{where} must be a list, got {value!r}")
        return tuple(value)
    return value


def from_plain(cls: type, data: dict, where: str = "settings"):
    """Rebuild an instance of the dataclass ``cls`` from `to_plain`'s dict.

    Fields missing from ``data`` keep their defaults; the class's own checks run as usual.

    Raises:
        ValueError: for a key that is not a field of ``cls`` or a value of the wrong shape,
            naming the field (``where.name``).
    """
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a mapping, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where}: unknown field {unknown[0]!r} of {cls.__name__}")
    hints = _hints(cls)
    values = {name: _convert(hints[name], value, f"{where}.{name}") for name, value in data.items()}
    return cls(**values)
