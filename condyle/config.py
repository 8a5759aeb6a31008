"""One toolkit for every input file: study, model, limb and paper-study files.

Every reader of a TOML/JSON table checks it with these helpers, so that every file gets
the same kind of message and the same error type, :class:`ConfigError` (a
``ValueError``). A message always names the file (or table), the key and the problem;
an unknown key is answered with the nearest valid name::

    studies/paper.toml: [oat]: unknown key 'level' (did you mean 'levels'?); allowed:
    delta_deg, delta_mm, flexion_range_deg, levels, parameters

Why not pydantic: it would give the same checks and a JSON schema, but it costs about
0.3 s at import and a compiled dependency, for about 150 lines of checks that the tables
here need (flat tables of numbers, strings and paths). The checks below are the single
place where numbers, ranges and keys are validated.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = [
    "ConfigError",
    "check_keys",
    "integer",
    "number",
    "string",
    "suggest",
    "table",
]


class ConfigError(ValueError):
    """A malformed input file or table (the message names the file, key and problem)."""


def suggest(name: str, candidates: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest candidate, or ``""`` if none is close.

    Dotted names are matched on the whole name first, then on their last part within
    the same group (``lateral.a_mn`` -> ``lateral.a_mm``, not a horn stiffness).
    """
    cands = [str(c) for c in candidates]
    if "." in name:
        head = name.rsplit(".", 1)[0]
        same = [c for c in cands if c.rsplit(".", 1)[0] == head]
        best = difflib.get_close_matches(name, same, n=1, cutoff=0.6)
        if best:
            return f" (did you mean {best[0]!r}?)"
    best = difflib.get_close_matches(name, cands, n=1, cutoff=0.6)
    return f" (did you mean {best[0]!r}?)" if best else ""


def _where(where: str, key: str | None) -> str:
    return f"{where}: {key}" if key else where


def table(value: Any, where: str) -> dict:
    """``value`` if it is a table (dict), else ``ConfigError("<where> must be a table")``."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a table, got {value!r}")
    return dict(value)


def check_keys(
    d: Mapping,
    allowed: Iterable[str],
    where: str,
    *,
    required: Iterable[str] = (),
    error: type[ConfigError] = ConfigError,
) -> None:
    """Refuse unknown keys (with the nearest valid name) and missing required ones."""
    allowed = sorted(set(allowed))
    for key in d:
        if key not in allowed:
            raise error(
                f"{where}: unknown key {key!r}{suggest(str(key), allowed)}; "
                f"allowed: {', '.join(allowed)}"
            )
    for key in required:
        if key not in d:
            raise error(f"{where}: missing key {key!r}")


def number(
    value: Any,
    where: str,
    key: str | None = None,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    error: type[ConfigError] = ConfigError,
) -> float:
    """A finite real number (not a bool) within the given bounds, as ``float``.

    ``low_open=True`` makes the lower bound exclusive (``> low``), likewise ``high_open``.
    """
    w = _where(where, key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise error(f"{w}: expected a finite number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise error(f"{w}: expected a finite number, got {value!r}")
    if low is not None and (v <= low if low_open else v < low):
        raise error(f"{w}: must be {'>' if low_open else '>='} {low:g}, got {value!r}")
    if high is not None and (v >= high if high_open else v > high):
        raise error(f"{w}: must be {'<' if high_open else '<='} {high:g}, got {value!r}")
    return v


def integer(
    value: Any,
    where: str,
    key: str | None = None,
    *,
    low: int | None = None,
    high: int | None = None,
    even: bool = False,
    error: type[ConfigError] = ConfigError,
) -> int:
    """An integer (not a bool, not a float) >= ``low`` and <= ``high``; ``even=True`` asks
    for an even one."""
    w = _where(where, key)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise error(f"{w}: expected an integer, got {value!r}")
    if low is not None and value < low:
        raise error(f"{w}: must be an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise error(f"{w}: must be an integer <= {high}, got {value!r}")
    if even and value % 2:
        raise error(f"{w}: must be an even integer, got {value!r}")
    return int(value)


def string(
    value: Any,
    where: str,
    key: str | None = None,
    *,
    choices: Iterable[str] | None = None,
    error: type[ConfigError] = ConfigError,
) -> str:
    """A non-empty string, optionally one of ``choices`` (nearest suggested)."""
    w = _where(where, key)
    if not isinstance(value, str) or not value:
        raise error(f"{w}: expected a non-empty string, got {value!r}")
    if choices is not None:
        choices = list(choices)
        if value not in choices:
            raise error(
                f"{w}: {value!r} is not one of {', '.join(choices)}"
                f"{suggest(value, choices)}"
            )
    return value
