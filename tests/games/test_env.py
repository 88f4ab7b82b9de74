"""The gymnasium environment over every registered task (a registry-driven contract)."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from twolip.errors import InvalidActionError, InvalidGridError, InvalidSettingsError, TwolipError
from twolip.games import get_game, task_names
from twolip.games.env import GridGameEnv
from twolip.games.sprites import CELL


def _make(task: str, **kwargs: Any) -> Any:
    return gymnasium.make(f"twolip/{task}-v0", **kwargs)


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("task", task_names())
def test_check_env(task: str, render_mode: str | None) -> None:
    env = _make(task, instance=3, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        check_env(env)


@pytest.mark.parametrize("task", task_names())
def test_spaces_fit_the_instance(task: str) -> None:
    game = get_game(task)
    for i in (0, 7, 19):
        codes = game.canonical_codes()[i]
        env = _make(task, instance=i)
        h, w = codes.shape
        assert env.observation_space.shape == (h, w)
        assert (env.observation_space.nvec == len(game.tokens)).all()
        assert env.action_space.nvec.tolist() == [h, w]
        assert env.unwrapped.tokens == game.tokens
        obs, info = env.reset()
        assert obs.dtype == np.int64
        assert obs.shape == (h, w)
        assert (obs == codes).all()
        assert info["grid"].tolist() == game.decode(codes).tolist()
        assert obs in env.observation_space


@pytest.mark.parametrize("task", task_names())
def test_reset_restores_the_initial_grid_whatever_the_seed(task: str) -> None:
    env = _make(task, instance=5)
    first, _ = env.reset(seed=1)
    env.action_space.seed(0)
    for _ in range(10):
        if env.step(env.action_space.sample())[2]:  # terminated: the episode is over
            break
    again, _ = env.reset(seed=2)
    assert (first == again).all()
    assert (env.reset()[0] == first).all()


@pytest.mark.parametrize("task", task_names())
def test_same_actions_same_observations(task: str) -> None:
    space = _make(task, instance=2).action_space
    space.seed(123)
    actions = [space.sample() for _ in range(40)]
    runs = []
    for _ in range(2):
        env = _make(task, instance=2)
        obs, _ = env.reset(seed=0)
        trace = [obs]
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(a)
            trace.append(obs)
            trace.append(np.array([reward, terminated, truncated], dtype=float))
            if terminated:
                break
        runs.append(trace)
    assert len(runs[0]) == len(runs[1])
    assert all(np.array_equal(a, b) for a, b in zip(*runs, strict=True))


def _never_ending_click(task: str, instance: int) -> tuple[int, int]:
    """A cell whose click, repeated 200 times, never ends the game."""
    game = get_game(task)
    start = game.canonical_codes()[instance]
    h, w = start.shape
    for r in range(h):
        for c in range(w):
            codes = start
            try:
                for _ in range(200):
                    codes, _, done = game.step_codes(codes, (r, c))
                    if done:
                        break
                else:
                    return r, c
            except TwolipError:
                continue
    raise AssertionError(f"{task}: no cell can be clicked 200 times without ending the game")


@pytest.mark.parametrize("task", task_names())
def test_registered_envs_truncate_at_200(task: str) -> None:
    env = _make(task, instance=0)
    action = _never_ending_click(task, 0)
    env.reset()
    for t in range(1, 201):
        _, _, terminated, truncated, _ = env.step(action)
        assert not terminated
        assert truncated == (t == 200), f"step {t}"
    raw = GridGameEnv(task, instance=0)  # the environment itself truncates at the horizon
    raw.reset()
    for t in range(1, 251):
        assert raw.step(action)[3] is (t >= get_game(task).horizon)


@pytest.mark.parametrize("task", task_names())
def test_expert_wins_through_the_env(task: str) -> None:
    game = get_game(task)
    env = _make(task, instance=4)
    _, info = env.reset()
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(game.expert(info["grid"]))
        if terminated or truncated:
            break
    assert terminated
    assert not truncated
    assert float(reward) > 0


@pytest.mark.parametrize("task", ["StopTheFall", "Chase"])
def test_a_won_game_pays_once_however_long_a_loop_keeps_stepping(task: str) -> None:
    game = get_game(task)
    env = _make(task, instance=4)
    _, info = env.reset()
    total = 0.0
    for _ in range(200):
        _, reward, terminated, _, info = env.step(game.expert(info["grid"]))
        total += float(reward)
        if terminated:
            break
    with pytest.warns(UserWarning, match="after the episode terminated"):
        _, reward, terminated, _, _ = env.step((0, 0))
    assert (total, float(reward), terminated) == (1.0, 0.0, True)
    _, reward, terminated, _, _ = env.step((0, 0))  # warned once: no second warning needed
    assert (float(reward), terminated) == (0.0, True)
    env.reset()
    _, reward, terminated, _, _ = env.step(game.expert(game.canonical_instances()[4]))
    assert not terminated or float(reward) == 1.0  # a fresh episode pays again


def test_bad_instance_index_is_a_clear_error() -> None:
    with pytest.raises(InvalidSettingsError, match=r"instances 0\.\.19, got instance=20"):
        _make("Chase", instance=20)
    with pytest.raises(InvalidSettingsError, match="got instance=-1"):
        _make("Chase", instance=-1)
    with pytest.raises(InvalidSettingsError, match="integer"):
        _make("Chase", instance="3")
    with pytest.raises(InvalidSettingsError, match="not both"):
        _make("Chase", instance=1, grid=get_game("Chase").canonical_instances()[0].tolist())
    with pytest.raises(InvalidSettingsError, match="render_mode"):
        GridGameEnv("Chase", render_mode="ansi")


def test_import_twolip_registers_the_envs_for_gymnasium_make() -> None:
    import subprocess
    import sys

    code = (
        "import gymnasium, twolip\n"
        "env = gymnasium.make('twolip/StopTheFall-v0', instance=3)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape)\n"
        "env2 = gymnasium.make('twolip.games:twolip/Chase-v0')\n"
        "print(env2.reset()[0].shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    game = get_game("StopTheFall")
    h, w = game.canonical_instances()[3].shape
    assert out.stdout.splitlines()[0] == str((h, w))
    assert out.stdout.splitlines()[1] == str(get_game("Chase").canonical_instances()[0].shape)


@pytest.mark.parametrize(
    "code",
    [
        "import twolip, sys\nassert 'gymnasium' not in sys.modules\nimport gymnasium\n",
        "import twolip.games.env, gymnasium\n",
        "import gymnasium, twolip\n",
        "import twolip, importlib.util\nassert importlib.util.find_spec('gymnasium')\n"
        "import gymnasium\n",
        "import twolip, threading, importlib.util\n"
        "ts = [threading.Thread(target=importlib.util.find_spec, args=('gymnasium',))"
        " for _ in range(8)]\n"
        "[t.start() for t in ts]; [t.join() for t in ts]\nimport gymnasium\n",
    ],
    ids=["twolip-first", "env-module-first", "gymnasium-first", "searched-first", "threads"],
)
def test_the_envs_are_registered_in_either_import_order(code: str) -> None:
    """Importing twolip does not import gymnasium (every command would pay for it); the tasks,
    one registered with ``register`` included, are registered when gymnasium is imported."""
    import subprocess
    import sys

    code = (
        "import twolip.games\n"
        "base = type(twolip.games.get_game('StopTheFall'))\n"
        "twolip.games.register('GymOrderCopy', type('GymOrderCopy', (base,), {}))\n"
        + code
        + "env = gymnasium.make('twolip/GymOrderCopy-v0')\n"
        "print(env.reset(seed=0)[0].shape, gymnasium.make('twolip/Chase-v0').reset()[0].shape)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()


def test_grid_keyword_takes_any_valid_layout() -> None:
    game = get_game("Chase")
    grid = game.generate(1, seed=5)[0]
    env = _make("Chase", grid=grid.tolist())
    obs, info = env.reset()
    assert obs.shape == grid.shape
    assert env.action_space.nvec.tolist() == list(grid.shape)
    assert (info["grid"] == grid).all()
    assert env.unwrapped.instance is None
    bad = grid.copy()
    bad[bad == "agent"] = "empty"
    with pytest.raises(InvalidGridError, match="agent"):
        _make("Chase", grid=bad.tolist())


def test_default_instance_is_0() -> None:
    env = _make("Chase")
    obs, _ = env.reset()
    assert (obs == get_game("Chase").canonical_codes()[0]).all()


def test_off_grid_click_is_refused() -> None:
    env = _make("Chase", instance=1)
    env.reset()
    with pytest.raises(InvalidActionError, match="off the"):
        env.step(np.array([9, 0]))


def test_render() -> None:
    game = get_game("Chase")
    env = _make("Chase", instance=1, render_mode="rgb_array")
    env.reset()
    h, w = game.canonical_codes()[1].shape
    img = env.render()
    assert img.shape == (h * CELL, w * CELL, 3)
    assert img.dtype == np.uint8
    env.step((0, 0))
    assert not np.array_equal(env.render(), img)
    quiet = _make("Chase", instance=1)
    quiet.reset()
    assert quiet.render() is None
