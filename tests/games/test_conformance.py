"""Exact conformance with the data recorded from the original implementation (../shared/ggg).

Every canonical layout, every random-click and noisy-expert trace, every expert rollout and every
edge case is replayed through ``step`` and ``expert`` and compared grid by grid.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from tests.conftest import load_ggg
from twolip.errors import ExpertError, UnsupportedStateError
from twolip.games import PAPER_TASKS, get_game


def _grid(rows: list[list[str]]) -> np.ndarray:
    return np.array(rows, dtype=object)


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_tokens_match_original_order(task: str) -> None:
    assert list(get_game(task).tokens) == load_ggg("layouts/ALL_TOKENS.json")[task]


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_canonical_layouts_are_the_originals(task: str) -> None:
    recorded = load_ggg(f"layouts/{task}.json")
    ours = get_game(task).canonical_instances()
    assert len(ours) == len(recorded) == 20
    for rec, grid in zip(recorded, ours, strict=True):
        assert grid.shape == (rec["height"], rec["width"]), f"instance {rec['id']}"
        assert grid.tolist() == rec["grid"], f"instance {rec['id']}"


def _replay(task: str, initial: list[list[str]], steps: list[dict[str, Any]], what: str) -> None:
    game = get_game(task)
    grid = _grid(initial)
    for i, step in enumerate(steps):
        before = grid.copy()
        grid, reward, done = game.step(grid, tuple(step["action"]))
        assert (before == _grid(initial if i == 0 else steps[i - 1]["grid"])).all(), "input mutated"
        assert grid.tolist() == step["grid"], f"{what} step {i}: grid differs"
        assert reward == step["reward"], f"{what} step {i}: reward {reward} != {step['reward']}"
        assert done == step["done"], f"{what} step {i}: done {done} != {step['done']}"


@pytest.mark.parametrize("folder", ["traces", "traces_noisy_expert"])
@pytest.mark.parametrize("task", PAPER_TASKS)
def test_recorded_traces_replay_exactly(task: str, folder: str) -> None:
    for trace in load_ggg(f"{folder}/{task}.json"):
        _replay(task, trace["initial_grid"], trace["steps"], f"{folder} id {trace['id']}")


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_expert_rollouts_replay_exactly(task: str) -> None:
    game = get_game(task)
    layouts = load_ggg(f"layouts/{task}.json")
    summary = {r["id"]: r for r in load_ggg(f"expert/{task}.json")}
    for full in load_ggg(f"expert_full/{task}.json"):
        grid = _grid(layouts[full["id"]]["grid"])
        assert len(full["actions"]) <= 200
        for t, action in enumerate(full["actions"]):
            assert game.expert(grid) == tuple(action), f"id {full['id']} step {t}: expert differs"
            grid, reward, done = game.step(grid, action)
            assert grid.tolist() == full["grids"][t], f"id {full['id']} step {t}: grid differs"
            assert reward == full["rewards"][t]
            assert done == full["dones"][t]
        rec = summary[full["id"]]
        assert rec["success"] and done
        assert rec["final_grid"] == grid.tolist()
        assert rec["num_steps"] == len(full["actions"])


def _edge_cases() -> list[dict[str, Any]]:
    return load_ggg("edge_cases/edge_cases.json")


@pytest.mark.parametrize("case", _edge_cases(), ids=lambda c: c["name"])
def test_edge_cases(case: dict[str, Any]) -> None:
    game = get_game(case["task"])
    kind = case.get("kind", "env_steps")
    if kind == "expert_policy_call":
        result = case["result"]
        if "exception" in result:
            with pytest.raises(ExpertError):
                game.expert(_grid(case["grid"]))
        else:
            assert game.expert(_grid(case["grid"])) == tuple(result["action"])
        return
    grid = _grid(case["initial_grid"])
    for i, step in enumerate(case["steps"]):
        if "policy_exception" in step:
            with pytest.raises(ExpertError):
                game.expert(grid)
            return
        if kind == "expert_rollout":
            assert game.expert(grid) == tuple(step["action"]), f"step {i}: expert differs"
        if "exception" in step:
            with pytest.raises(UnsupportedStateError):
                game.step(grid, tuple(step["action"]))
            return
        grid, reward, done = game.step(grid, tuple(step["action"]))
        assert grid.tolist() == step["grid"], f"step {i}: grid differs"
        assert (reward, done) == (step["reward"], step["done"]), f"step {i}"
