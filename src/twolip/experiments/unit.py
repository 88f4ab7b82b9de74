"""The unit of work of the experiment sweeps: its fields, key, JSON form and validation.

A unit is one (task, method, number of demonstrations, seed) with its settings. Its key (its
JSON, less the options that only say how it runs) identifies its record in a results store, so
it must not change for units already stored. Running a unit is
:func:`twolip.experiments.methods.run_unit`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from functools import cache
from typing import Any

from twolip.bounds import BOUNDS
from twolip.bounds import check as check_bound
from twolip.errors import InvalidSettingsError, TwolipError, UnitError
from twolip.experiments.method_names import KEY_SPELLING, canonical_method
from twolip.games import get_game
from twolip.splits import GENERATED_SEED

_BOUNDED_FIELDS = {
    "num_demos": "num_demos",
    "seed": "seed",
    "generated": "generated",
    "gen_seed": "gen_seed",
    "horizon": "horizon",
}
"""Each integer field of a unit and its entry in :data:`twolip.bounds.BOUNDS`."""

RUN_OPTIONS = frozenset(
    {"llm_max_concurrent", "llm_timeout_s", "llm_total_timeout_s", "llm_retries"}
)
"""Unit options that say how a unit runs, not what it computes: left out of its key, so a
sweep resumed with another request limit, timeout or retry count keeps its finished units."""


_LLM_SAMPLING = ("model", "temperature", "top_p", "max_tokens")
"""The LLM settings a reply depends on, whose defaults a unit does not record."""


@cache
def settings_version() -> str:
    """What a record's numbers depend on besides its unit: the package version and a digest of
    every default a method applies (a changed default makes old records incomparable): the
    learning settings, the few-shot learner values and the strategies chosen by the number of
    demonstrations, the LPP baseline's settings and budgets, the FCN's, and the LLM's model and
    sampling (temperature, top_p, max_tokens). Every record carries it; ``twolip records
    import`` refuses records of another version."""
    from dataclasses import asdict, fields

    from twolip import __version__
    from twolip.baselines.fcn import FCNSettings
    from twolip.baselines.lpp import LPP_DATASET, LPP_LEARNER, LPP_PROGRAMS
    from twolip.induction.strategies import default_strategies
    from twolip.learner import FEW_SHOT
    from twolip.llm.config import LLMConfig
    from twolip.pipeline import LearnSettings

    defaults = LearnSettings()
    llm = {f.name: f.default for f in fields(LLMConfig) if f.name in _LLM_SAMPLING}
    shape = {
        "learn": defaults.to_json(),
        "learner": defaults.learner.settings(),
        "dataset": defaults.dataset.to_json(),
        "few_shot": FEW_SHOT,
        "strategies": {n: default_strategies(n, defaults.few_shot_max_demos) for n in range(1, 11)},
        "lpp": {"learner": LPP_LEARNER, "dataset": LPP_DATASET, "programs": LPP_PROGRAMS},
        "fcn": asdict(FCNSettings()),
        "llm": llm,
    }
    digest = hashlib.sha256(json.dumps(shape, sort_keys=True, default=str).encode()).hexdigest()
    return f"{__version__}+{digest[:12]}"


@dataclass(frozen=True)
class Unit:
    task: str
    method: str
    num_demos: int
    seed: int
    generated: int = 20
    gen_seed: int = GENERATED_SEED
    horizon: int | None = None
    """Steps per episode; None is the game's own horizon (200 for the built-in games), which
    the unit then records."""
    options: tuple[tuple[str, Any], ...] = ()
    """Method options, e.g. (("rounds", 5),) or (("use_map", True),)."""
    scale: tuple[float, float] | None = None
    """Board size of the generated instances, as in :meth:`~twolip.games.Game.generate_codes`
    (None: the generator's own sizes). Left out of the JSON when None, so the keys of units
    made before it existed are unchanged."""

    def __post_init__(self) -> None:
        if isinstance(self.method, str):
            object.__setattr__(self, "method", canonical_method(self.method))
        for name, entry in _BOUNDED_FIELDS.items():
            value = getattr(self, name)
            if value is not None:
                check_bound(entry, value, name)
        if self.horizon is None:
            object.__setattr__(self, "horizon", get_game(self.task).horizon)
        if isinstance(self.scale, (list, tuple)):  # (1, 2) and [1.0, 2.0] are one unit
            object.__setattr__(self, "scale", tuple(float(x) for x in self.scale))

    @property
    def key(self) -> str:
        """The unit's identity: everything that shapes its record (not how it is run)."""
        data = self.to_json()
        base, colon, budget = self.method.partition(":")
        data["method"] = KEY_SPELLING.get(base, base) + colon + budget
        return _key_json(data)

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["options"] = dict(self.options)
        if self.scale is None:
            del data["scale"]
        else:
            data["scale"] = list(self.scale)
        return data

    @classmethod
    def from_json(cls, data: Any) -> Unit:
        """The unit of a JSON object; :class:`UnitError` says which field is wrong."""
        if not isinstance(data, dict):
            raise UnitError(f"expected a unit as a JSON object, got a {type(data).__name__}")
        unknown = sorted(set(data) - set(_UNIT_FIELDS))
        if unknown:
            raise UnitError(
                f"unknown unit field(s) {', '.join(map(repr, unknown))}; expected "
                + ", ".join(_UNIT_FIELDS)
            )
        for name in ("task", "method", "num_demos", "seed"):
            if name not in data:
                raise UnitError(f"the unit has no {name!r}")
        checks = {
            "task": lambda v: isinstance(v, str),
            "method": lambda v: isinstance(v, str),
            "options": lambda v: isinstance(v, dict),
        }
        for name, ok in checks.items():
            if name in data and not ok(data[name]):
                raise UnitError(f"unit field {name!r}: bad value {data[name]!r:.80}")
        for name, entry in _BOUNDED_FIELDS.items():
            if name in data and not BOUNDS[entry].accepts(data[name]):
                raise UnitError(BOUNDS[entry].message(f"unit field {name!r}", data[name]))
        game = get_game(data["task"])  # an unknown task is an UnknownTaskError
        from twolip.experiments.methods import check_method  # lazy: methods imports this module

        d = dict(data)
        d["options"] = tuple(sorted(dict(d.get("options", {})).items()))
        try:  # a budget or an option the method cannot take fails here, not in a worker
            check_method(d["method"], dict(d["options"]))
        except InvalidSettingsError as exc:
            raise UnitError(f"unit {exc}") from None
        if d.get("scale") is not None:
            d["scale"] = _scale(d["scale"])
            try:  # a size the task cannot draw fails here, not after learning
                game.side_range(d["scale"])
            except InvalidSettingsError as exc:
                raise UnitError(f"unit field 'scale': {exc}") from None
        return cls(**d)

    @classmethod
    def of_record(cls, record: dict[str, Any]) -> Unit:
        """The unit a result record was made by (records hold the unit's fields and more)."""
        return cls.from_json(
            {
                f.name: record[f.name]
                for f in fields(cls)
                if f.name not in _LATER_FIELDS or f.name in record
            }
        )

    def option(self, name: str, default: Any) -> Any:
        return dict(self.options).get(name, default)


def _key_json(data: dict[str, Any]) -> str:
    data = dict(data)
    options = data.get("options")
    if isinstance(options, dict):
        data["options"] = {k: v for k, v in options.items() if k not in RUN_OPTIONS}
    return json.dumps(data, sort_keys=True, default=str)


def stored_key(record: dict[str, Any]) -> str:
    """The key of the unit a stored ``record`` says it was made by: its unit's, or, for a
    record whose unit this twolip can no longer build (a plug-in method since removed), the
    key its unit fields spell. KeyError names a unit field the record lacks."""
    try:
        return Unit.of_record(record).key
    except TwolipError:
        pass
    data = {name: record[name] for name in _UNIT_FIELDS if name not in _LATER_FIELDS}
    if record.get("scale") is not None:
        data["scale"] = record["scale"]
    return _key_json(data)


_UNIT_FIELDS = (
    "task",
    "method",
    "num_demos",
    "seed",
    "generated",
    "gen_seed",
    "horizon",
    "options",
    "scale",
)
_LATER_FIELDS = frozenset({"scale"})
"""Fields added after records were first stored: a record without one has the default."""


def _scale(value: Any) -> tuple[float, float]:
    """A unit's ``scale`` field: a ``[lo, hi]`` pair of finite numbers, 0 < lo <= hi."""
    pair: tuple[float, float] | None = None
    if (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
    ):
        try:
            lo, hi = float(value[0]), float(value[1])
        except OverflowError:  # an int too large for a float
            lo = hi = math.nan
        if math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi:
            pair = (lo, hi)
    if pair is None:
        raise UnitError(
            f"unit field 'scale': bad value {value!r:.80}; expected a [lo, hi] pair of numbers "
            "with 0 < lo <= hi (the generated boards' longer side in largest canonical sides), "
            "e.g. [1, 2]"
        )
    return pair
