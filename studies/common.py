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

import twolip_suite  # noqa: E402  (registers the suite's tasks)
from twolip.data import DatasetSettings  # noqa: E402
from twolip.games import PAPER_TASKS  # noqa: E402
from twolip.induction.strategies import STRATEGIES, Strategy  # noqa: E402
from twolip.learner import PolicyLearner  # noqa: E402
from twolip.pipeline import LearnSettings  # noqa: E402

STUDY_STRATEGIES = (
    Strategy(
        "screen-map-1000-rays-symmetries",
        2,
        1,
        "screen-map-1000-rays plus the symmetry family (a pattern in every orientation the "
        "game declares, tokens renamed)",
        1000,
        ("rays", "symmetries"),
    ),
    Strategy(
        "screen-map-1000-rays-rotations-symmetries",
        2,
        1,
        "screen-map-1000-rays-rotations plus the symmetry family",
        1000,
        ("rays", "rotations", "symmetries"),
    ),
    Strategy(
        "screen-map-1000-rays-rotations-symmetries-counts-nearest",
        2,
        1,
        "screen-map-1000-rays-rotations-symmetries plus the count and nearest families",
        1000,
        ("rays", "rotations", "symmetries", "counts", "nearest"),
    ),
)
"""Strategies a study may name beside the product's own (added to its registry here)."""
STRATEGIES.update((s.name, s) for s in STUDY_STRATEGIES)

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


def arm_settings(arm: dict[str, Any], seed: int) -> LearnSettings:
    """The product's default settings with an arm's overrides: ``learner.X`` keys or learner
    field names set :class:`PolicyLearner` fields, ``dataset.X`` the dataset's, others
    :class:`LearnSettings` fields."""
    learner: dict[str, Any] = {}
    dataset: dict[str, Any] = {}
    settings: dict[str, Any] = {}
    for key, value in arm.items():
        name = key.split(".", 1)[-1]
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
