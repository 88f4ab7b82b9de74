"""The one table of every count and seed twolip takes, whichever door it comes in by.

A command-line option, a sweep unit's JSON, a model or record file and a Python call all check
a seed or a count against the same :data:`BOUNDS` entry, before any work starts, and refuse it
with the same message (``seed must be an integer in 0..4294967295 (a seed numpy accepts), got
-1``), so no door lets through what another refuses, and no count is so large that the work it
asks for exhausts memory before anything is said.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from twolip.errors import InvalidSettingsError
from twolip.settings_checks import is_integer


@dataclass(frozen=True)
class Bound:
    """The integers ``low..high`` a setting accepts, and what such an integer counts."""

    low: int
    high: int
    meaning: str

    def message(self, label: str, value: Any) -> str:
        shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
        return (
            f"{label} must be an integer in {self.low}..{self.high} ({self.meaning}), got {shown}"
        )

    def accepts(self, value: Any) -> bool:
        return is_integer(value) and self.low <= value <= self.high


MAX_SEED = 2**32 - 1
"""numpy's seed range: every random stream is a numpy Generator (or scikit-learn's state)."""

BOUNDS: dict[str, Bound] = {
    "seed": Bound(0, MAX_SEED, "a seed numpy accepts"),
    "gen_seed": Bound(0, MAX_SEED, "the generated instances' seed, as numpy accepts"),
    "num_demos": Bound(1, 10, "demonstrations drawn from the training instances 0-9"),
    "programs": Bound(1, 100_000, "the oracle grammar's first N programs"),
    "rounds": Bound(0, 100, "repair rounds"),
    "queries": Bound(0, 100_000, "repair queries"),
    "particles": Bound(1, 10_000, "posterior particles kept"),
    "num_negatives": Bound(1, 10_000, "sampled negatives per state"),
    "seeds": Bound(1, 10_000, "seeds per sweep cell"),
    "generated": Bound(0, 100_000, "generated held-out instances"),
    "instances": Bound(1, 100_000, "generated instances"),
    "horizon": Bound(1, 100_000, "steps per episode"),
    "workers": Bound(1, 64, "sandbox worker processes"),
    "jobs": Bound(1, 256, "local worker processes"),
    "max_requests": Bound(1, 1_000_000, "real LLM requests"),
    "max_concurrent": Bound(1, 1024, "LLM requests in flight"),
    "llm_retries": Bound(0, 100, "retries of a failed LLM request"),
    "top": Bound(1, 10_000, "particles shown"),
}
"""Every count and seed twolip takes, by name. Twolip's own defaults sit well inside each
range; the upper ends stop requests whose work would not fit in memory or in a day."""


def check(name: str, value: Any, label: str | None = None) -> int:
    """``value`` as an int when the ``name`` bound accepts it, else
    :class:`~twolip.errors.InvalidSettingsError` with the table's message (``label``: how the
    door calls the setting, by default ``name``)."""
    b = BOUNDS[name]
    if not b.accepts(value):
        raise InvalidSettingsError(b.message(label or name, value))
    return int(value)


def check_optional(name: str, value: Any, label: str | None = None) -> int | None:
    """None, or :func:`check`."""
    return None if value is None else check(name, value, label)


def argparse_type(name: str, label: str | None = None) -> Callable[[str], int]:
    """An argparse type for the ``name`` bound: the integer, or the table's message (the text
    shown as the integer it spells, when it spells one)."""
    b = BOUNDS[name]

    def parse(text: str) -> int:
        try:
            value: Any = int(text)
        except ValueError:
            value = text
        if not b.accepts(value):
            raise argparse.ArgumentTypeError(b.message(label or name, value))
        return int(value)

    parse.__name__ = name
    return parse
