"""The learner never reads the task's name: a built-in game registered again under a random
name learns the very same model (its JSON equal but for the task's name and the timings)."""

from __future__ import annotations

import json
import random
import string
from typing import Any

import pytest

from twolip.games import register, unregister
from twolip.pipeline import LearnSettings, learn_policy


def _comparable(model: dict[str, Any]) -> str:
    model.pop("versions", None)
    model.pop("task", None)
    stats = model["stats"]
    stats.pop("learn_seconds", None)
    for record in [*stats.get("strategies", []), *stats.get("rounds", [])]:
        record.pop("seconds", None)
    return json.dumps(model, sort_keys=True)


@pytest.mark.parametrize(("task", "target"), [("Chase", "twolip.games.chase:Chase")])
def test_a_game_under_another_name_learns_the_same_model(task: str, target: str) -> None:
    name = "Copy" + "".join(random.Random(7).choices(string.ascii_letters, k=12))
    register(name, target)
    try:
        original = learn_policy(task, [1, 4], LearnSettings()).policy
        renamed = learn_policy(name, [1, 4], LearnSettings()).policy
        assert renamed.task == name
        assert _comparable(renamed.to_json()) == _comparable(original.to_json())
        original.close()
        renamed.close()
    finally:
        unregister(name)
