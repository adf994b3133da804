"""Typed checks for values read from user files (rig TOML, calibration JSON).

Each helper returns the value with its proper type or raises ConfigError
naming where the value sits and what was expected, so a bad file gives one
readable line instead of a traceback or, worse, a silent misparse (a string
split into characters, "1.5" taken as a number, `true` taken as 1).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TypeVar

from .errors import ConfigError

T = TypeVar("T")


def show(key: object) -> str:
    """A key or name fit for a one-line message (quoted when it holds control characters)."""
    text = str(key)
    return text if text.isprintable() and text.strip() == text and text else repr(text)


def _got(value: object) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def number(value: object, where: str, finite: bool = True) -> float:
    """A JSON/TOML number (int or float, not bool, not a string) as float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: expected a number, got {_got(value)}")
    out = float(value)
    if finite and not math.isfinite(out):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    return out


def string(value: object, where: str) -> str:
    """A string, nothing else."""
    if not isinstance(value, str):
        raise ConfigError(f"{where}: expected a string, got {_got(value)}")
    return value


def optional_string(value: object, where: str) -> str | None:
    return None if value is None else string(value, where)


def string_list(value: object, where: str) -> list[str]:
    """A list of strings (a lone string is refused: it would be split into characters)."""
    if not isinstance(value, list):
        raise ConfigError(f"{where}: expected a list of strings, e.g. [\"a\", \"b\"], got {_got(value)}")
    for i, item in enumerate(value):
        string(item, f"{where}[{i}]")
    return list(value)


def table(value: object, where: str) -> dict[str, Any]:
    """A table / object (dict with string keys)."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a table, got {_got(value)}")
    return value


def table_list(value: object, where: str) -> list[dict[str, Any]]:
    """A list of tables (TOML `[[name]]`)."""
    if not isinstance(value, list):
        raise ConfigError(f"{where}: expected a list of tables ([[...]] sections), got {_got(value)}")
    return [table(item, f"{where}[{i}]") for i, item in enumerate(value)]


def choice(value: object, choices: Iterable[str], where: str) -> str:
    """A string out of `choices`."""
    options = tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise ConfigError(f"{where}: expected one of {', '.join(options)}, got {_got(value)}")
    return value


def known_keys(data: dict[str, Any], allowed: Iterable[str], where: str) -> None:
    """Refuse keys a reader would silently ignore (usually a typo)."""
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(show, unknown))} "
                          f"(known: {', '.join(sorted(allowed))})")


def number_records(value: object, names: Iterable[str], record: type[T], where: str, what: str,
                   finite: bool = True) -> dict[str, T]:
    """A table with one entry per name (none missing), each a table of numbers for the fields of the
    dataclass `record` (unknown keys refused, absent ones left at the field's default)."""
    data = table(value, where)
    out = {}
    for name in names:
        if name not in data:
            raise ConfigError(f"{where}: table incomplete ({what} {show(name)} missing)")
        entry = table(data[name], f"{where}.{name}")
        known_keys(entry, record.__dataclass_fields__, f"{where}.{name}")
        out[name] = record(**{k: number(v, f"{where}.{name}.{k}", finite=finite) for k, v in entry.items()})
    return out


def read_text(path: str | Path, what: str) -> str:
    """A user file as UTF-8 text; ConfigError if it cannot be read or is not UTF-8."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {path} is not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})") \
            from exc
