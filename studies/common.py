"""What the studies share: the task groups (the paper's five and the development suite), arms
of settings on top of the product's defaults, and reading their result files.

A study runs outside the library: it imports the suite from ``suite/src`` (which registers its
tasks) and never changes a default itself; what it measures is written to ``studies/results``.
"""

from __future__ import annotations

import csv
import json
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "suite" / "src"))

import clause_pruning  # noqa: E402
import click_patterns  # noqa: E402
import line_counts  # noqa: E402
import neighbour_counts  # noqa: E402
import reordered_clicks  # noqa: E402
import start_anchors  # noqa: E402
import study_strategies  # noqa: E402, F401  (registers the studies' strategies)
import tree_ties  # noqa: E402
import twolip_suite  # noqa: E402  (registers the suite's tasks)
from twolip.data import DatasetSettings  # noqa: E402
from twolip.games import PAPER_TASKS  # noqa: E402
from twolip.induction.strategies import Strategy, register_strategy  # noqa: E402
from twolip.learner import PolicyLearner  # noqa: E402
from twolip.pipeline import LearnSettings  # noqa: E402

FAMILY_SETS: dict[str, tuple[str, ...]] = {
    "rays-symmetries": ("rays", "symmetries"),
    "rays-rotations-symmetries": ("rays", "rotations", "symmetries"),
    "rays-rotations-symmetries-counts-nearest": (
        "rays",
        "rotations",
        "symmetries",
        "counts",
        "nearest",
    ),
    "all-but-rotations": ("rays", "symmetries", "patterns", "counts", "nearest"),
    "all-but-rays": ("rotations", "symmetries", "patterns", "counts", "nearest"),
    "all-but-patterns": ("rays", "rotations", "symmetries", "counts", "nearest"),
    "all-but-symmetries": ("rays", "rotations", "patterns", "counts", "nearest"),
    "all-but-nearest": ("rays", "rotations", "symmetries", "patterns", "counts"),
    "sym-patterns-counts": ("symmetries", "patterns", "counts"),
    "rays-sym-patterns-counts": ("rays", "symmetries", "patterns", "counts"),
}
STUDY_STRATEGIES = tuple(
    Strategy(
        f"screen-map-1000-{name}",
        2,
        1,
        f"screen-map from the grammar's first 1000 programs with the families {', '.join(fams)}",
        1000,
        fams,
    )
    for name, fams in FAMILY_SETS.items()
)
"""Strategies a study may name beside the product's own (added to its registry here)."""
for _strategy in STUDY_STRATEGIES:
    register_strategy(_strategy)

GROUPS: dict[str, tuple[str, ...]] = {
    "paper": PAPER_TASKS,
    "suite": tuple(twolip_suite.TASKS),
}
"""Task groups a study names with ``--tasks paper suite`` (or by task names)."""

LEARNER_FIELDS = {f.name for f in fields(PolicyLearner) if f.init}
SETTINGS_FIELDS = {f.name for f in fields(LearnSettings) if f.init} - {"learner", "dataset"}
DATASET_FIELDS = {f.name for f in fields(DatasetSettings) if f.init}


def tasks_of(names: list[str]) -> list[str]:
    """Task names, with group names expanded, each once."""
    out: list[str] = []
    for name in names:
        for task in GROUPS.get(name, (name,)):
            if task not in out:
                out.append(task)
    return out


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


PRIOR_KEYS = {
    "prior.counting": "COUNTING_PROBABILITY",
    "prior.nearest": "NEAREST_SHARE",
    "prior.pattern": "PATTERN_PART_LOG_PRIOR",
    "prior.line": "LINE_PROBABILITY",
}
"""Arm keys that set a constant of the program prior (twolip.features.dsl.grammar) for the
runs of that arm: what a study compares, not a product option."""
STRATEGY_KEYS = {
    "strategies.default": "DEFAULT_STRATEGIES",
    "strategies.many": "MANY_DEMO_STRATEGIES",
}
"""Arm keys that set the strategies the product runs when an arm names none itself
(twolip.induction.strategies): ``strategies.default`` at 1-5 demonstrations,
``strategies.many`` above. The arms of ``arms/regimes.json`` set the strategies of each
number of demonstrations (``strategies.one``, ``.few``, ``.many``), which the product chose
between by that number when they ran (the commit of ``results/regimes.csv``)."""
STUDY_KEYS = {
    "negatives.reordered",
    "trees.ties",
    "patterns.click",
    "families.lines",
    "compress.beam",
    "compress.prune",
    "start.anchors",
    "families.beside",
}
"""Arm keys a study module carries out (``reordered_clicks.py``, ``tree_ties.py``,
``click_patterns.py``, ``line_counts.py``, ``clause_pruning.py``,
``start_anchors.py``, ``neighbour_counts.py``), not the product's settings."""
_DEFAULTS: dict[str, Any] = {}


def apply_globals(arm: dict[str, Any]) -> None:
    """Set the prior constants and regime strategies an arm names (the product's otherwise),
    and forget every program built under other ones."""
    from twolip.features import engine
    from twolip.features.dsl import families, grammar
    from twolip.induction import guided, strategies

    for key, name in PRIOR_KEYS.items():
        _DEFAULTS.setdefault(name, getattr(grammar, name))
        setattr(grammar, name, float(arm.get(key, _DEFAULTS[name])))
    for key, name in STRATEGY_KEYS.items():
        _DEFAULTS.setdefault(name, getattr(strategies, name))
        setattr(strategies, name, tuple(arm.get(key, _DEFAULTS[name])))
    reordered_clicks.install(arm.get("negatives.reordered"))
    tree_ties.install(arm.get("trees.ties"))
    click_patterns.install(arm.get("patterns.click"))
    line_counts.install(arm.get("families.lines"), arm.get("compress.beam"))
    clause_pruning.install(arm.get("compress.prune"))
    start_anchors.install(arm.get("start.anchors"))
    neighbour_counts.install(arm.get("families.beside"))
    for cached in (
        families._count_programs,
        families._line_programs,
        families._nearest_programs,
        families._pattern_programs,
        families._symmetry_programs,
        engine._parse,
        guided._pool_programs,
    ):
        cached.cache_clear()


def arm_settings(arm: dict[str, Any], seed: int) -> LearnSettings:
    """The product's default settings with an arm's overrides: ``learner.X`` keys or learner
    field names set :class:`PolicyLearner` fields, ``dataset.X`` the dataset's, others
    :class:`LearnSettings` fields."""
    learner: dict[str, Any] = {}
    dataset: dict[str, Any] = {}
    settings: dict[str, Any] = {}
    for key, value in arm.items():
        name = key.split(".", 1)[-1]
        if key in PRIOR_KEYS or key in STRATEGY_KEYS or key in STUDY_KEYS:
            continue
        if key.startswith("dataset.") and name in DATASET_FIELDS:
            dataset[name] = _tuples(value)
        elif (key.startswith("learner.") or key in LEARNER_FIELDS) and name in LEARNER_FIELDS:
            learner[name] = _tuples(value)
        elif key in SETTINGS_FIELDS:
            settings[key] = _tuples(value)
        else:
            raise SystemExit(f"unknown setting {key!r} in an arm")
    base = LearnSettings(workers=1, **settings)
    base.learner = replace(base.learner, seed=seed, **learner)
    if dataset:
        base.dataset = replace(base.dataset, **dataset)
    return base


def load_arms(text: str) -> dict[str, dict[str, Any]]:
    """Arms as a JSON object of name -> overrides, inline or in a file."""
    if not text.lstrip().startswith("{"):
        text = Path(text).read_text()
    arms: dict[str, dict[str, Any]] = json.loads(text)
    for arm in arms.values():
        arm_settings(arm, 0)  # an unknown key fails now, not in a worker
    return arms


def read_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def emit(text: str, out: Path | None) -> None:
    """Print a study's table and, when ``out`` is given, write it there too."""
    if out is not None:
        out.write_text(text)
    print(text)
