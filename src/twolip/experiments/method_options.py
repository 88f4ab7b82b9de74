"""What a sweep unit may ask of a built-in method: its options, checked by name and type, and
the program budgets of ``dsl:N`` / ``lpp:N``. An option a method does not read would
otherwise become part of the unit's key silently, and ``bool("false")`` would ask for MAP mode.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from twolip.bounds import BOUNDS
from twolip.bounds import check as check_bound
from twolip.errors import InvalidSettingsError
from twolip.experiments.method_names import canonical_method
from twolip.games import task_names
from twolip.settings_checks import check_choice, check_flag, check_number

MAX_ROUNDS = BOUNDS["rounds"].high
"""The most repair rounds a unit may ask for (the paper uses 8; each round is a learning pass)."""
MAX_PROGRAMS = BOUNDS["programs"].high
"""The largest program budget of ``dsl:N`` / ``lpp:N``: the grammar's first 100000
programs take seconds to enumerate and minutes to run on every example."""
BUDGETED = ("dsl", "lpp")
"""Methods that take a program budget as ``NAME:N``."""
LLM_OPTIONS = (
    "llm_model",
    "llm_base_url",
    "llm_api_key_env",
    "llm_cache",
    "llm_offline",
    "llm_max_concurrent",
    "llm_timeout_s",
    "llm_total_timeout_s",
    "llm_retries",
)
"""The options of the LLM methods' client (see ``twolip.cli.common.llm_options``)."""


def _text(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InvalidSettingsError(f"{name} must be a non-empty string, got {value!r:.80}")
    return value


def _seconds(name: str, value: Any) -> float:
    return check_number(name, value, 0, 10**7, low_open=True, high_open=False)


OPTION_CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "rounds": lambda n, v: check_bound("rounds", v, n),
    "use_map": check_flag,
    "source": lambda n, v: check_choice(n, v, task_names()),
    "llm_model": _text,
    "llm_base_url": _text,
    "llm_api_key_env": _text,
    "llm_cache": _text,
    "llm_offline": check_flag,
    "llm_max_concurrent": lambda n, v: check_bound("max_concurrent", v, n),
    "llm_timeout_s": _seconds,
    "llm_total_timeout_s": _seconds,
    "llm_retries": lambda n, v: check_bound("llm_retries", v, n),
}
"""How each option of the built-in methods is checked: ``check(name, value)`` raises
:class:`~twolip.errors.InvalidSettingsError`."""


def check_budget(name: str) -> None:
    """``dsl:N`` and ``lpp:N`` take N in 1..MAX_PROGRAMS; no other method a budget."""
    base, colon, budget = canonical_method(name).partition(":")
    if not colon:
        return
    digits = budget.isascii() and budget.isdigit() and len(budget) <= 7
    if base in BUDGETED and digits and not BOUNDS["programs"].accepts(int(budget)):
        raise InvalidSettingsError(
            f"bad method {name!r:.80}: " + BOUNDS["programs"].message(f"N of {base}:N", int(budget))
        )
    if base not in BUDGETED or not digits:
        raise InvalidSettingsError(
            f"bad method {name!r:.80}: only {' and '.join(BUDGETED)} take a budget, as "
            f"{base if base in BUDGETED else 'dsl'}:N with N in 1..{MAX_PROGRAMS} "
            "(the grammar's first N programs)"
        )
