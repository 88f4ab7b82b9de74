"""Typed checks of settings given by a user (learner, dataset): one message style for all.

Each check raises :class:`twolip.errors.InvalidSettingsError` naming the setting, what it
accepts and what came, so a bad value is refused before any work starts rather than deep inside
numpy or scikit-learn. Booleans are not numbers here (``True`` is not a count).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from numbers import Integral, Real
from typing import Any

from twolip.errors import InvalidSettingsError


def _refuse(name: str, expected: str, value: Any) -> InvalidSettingsError:
    return InvalidSettingsError(f"{name} must be {expected}, got {value!r}")


def is_integer(value: Any) -> bool:
    return isinstance(value, Integral) and not isinstance(value, bool)


def check_integer(
    name: str, value: Any, minimum: int, *, maximum: int | None = None, meaning: str = ""
) -> int:
    """``value`` as an int if it is an integer in ``[minimum, maximum]``."""
    bound = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
    if not is_integer(value) or value < minimum or (maximum is not None and value > maximum):
        raise _refuse(name, f"an integer {bound}{meaning}", value)
    return int(value)


def check_optional_integer(name: str, value: Any, minimum: int, meaning: str = "") -> int | None:
    """``None``, or an integer >= ``minimum``."""
    if value is None:
        return None
    if not is_integer(value) or value < minimum:
        raise _refuse(name, f"None or an integer >= {minimum}{meaning}", value)
    return int(value)


def check_number(
    name: str,
    value: Any,
    low: float,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = True,
    meaning: str = "",
) -> float:
    """``value`` as a float if it is a finite real number in the interval given."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)
        ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        raise _refuse(name, f"a finite number in {interval}{meaning}", value)
    return float(value)


def check_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """``value`` if it is one of ``choices`` (exactly: names are case-sensitive)."""
    options = tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise _refuse(name, f"one of {', '.join(options)}", value)
    return value


def check_distinct(what: str, names: Iterable[Any]) -> list[Any]:
    """``names`` as a list if none is listed twice (a task or strategy run twice would count
    twice in every table); else :class:`~twolip.errors.InvalidSettingsError` naming it."""
    items = list(names)
    twice = [n for i, n in enumerate(items) if n in items[:i]]
    if twice:
        raise InvalidSettingsError(
            f"{what} {twice[0]} is listed twice in {','.join(map(str, items))}; list each once"
        )
    return items


def check_flag(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _refuse(name, "True or False", value)
    return value


def check_integers(
    name: str, value: Any, minimum: int, *, maximum: int | None = None, meaning: str = ""
) -> tuple[int, ...]:
    """A non-empty sequence of integers, each in ``[minimum, maximum]``, as a tuple."""
    bound = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
    expected = f"a non-empty tuple of integers {bound}{meaning}"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise _refuse(name, expected, value)
    items = tuple(value)
    bad = [
        v
        for v in items
        if not is_integer(v) or v < minimum or (maximum is not None and v > maximum)
    ]
    if not items or bad:
        raise _refuse(name, expected, value)
    return tuple(int(v) for v in items)
