"""The FCN baseline: architecture, any grid size, determinism, imitation, persistence, no torch.

Tests that need PyTorch skip without it; the missing-torch error is checked everywhere.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from twolip.data import Demonstration, collect_demonstrations
from twolip.errors import InvalidGridError, ModelFileError
from twolip.games import get_game

if TYPE_CHECKING:
    from twolip.baselines.fcn import FCNPolicy

needs_torch = pytest.mark.skipif(
    importlib.util.find_spec("torch") is None, reason="PyTorch (twolip[fcn]) is not installed"
)
TOKENS = ("empty", "token")
SMALL = {"channels": 8, "steps": 30}


def _find_the_token(shapes: list[tuple[int, int]], seed: int) -> list[Demonstration]:
    """A game-free task: the expert clicks the one 'token' cell, on grids of mixed shapes."""
    rng = np.random.default_rng(seed)
    demos = []
    for k, (h, w) in enumerate(shapes):
        states, actions = [], []
        for _ in range(3):
            codes = np.zeros((h, w), dtype=np.int8)
            r, c = int(rng.integers(h)), int(rng.integers(w))
            codes[r, c] = 1
            states.append(codes)
            actions.append((r, c))
        demos.append(Demonstration(instance_id=k, states=states, actions=actions, success=True))
    return demos


def _policy(**settings: Any) -> FCNPolicy:
    from twolip.baselines.fcn import FCNPolicy, FCNSettings

    return FCNPolicy(TOKENS, FCNSettings(**settings))


def _accuracy(policy: FCNPolicy, demos: list[Demonstration]) -> float:
    rng = np.random.default_rng(0)
    hits = [
        policy.act(s, rng) == a for d in demos for s, a in zip(d.states, d.actions, strict=True)
    ]
    return float(np.mean(hits))


def test_clear_error_without_torch(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "torch", None)  # makes `import torch` fail
    monkeypatch.delitem(sys.modules, "twolip.baselines.fcn", raising=False)
    fcn = importlib.import_module("twolip.baselines.fcn")  # imports fine without torch
    settings = fcn.FCNSettings(channels=4)
    with pytest.raises(ImportError, match=r"pip install 'twolip\[fcn\]'"):
        fcn.FCNPolicy(TOKENS, settings)
    with pytest.raises(ImportError, match="PyTorch"):
        fcn.FCNPolicy.from_json(
            {
                "format": fcn.FORMAT,
                "format_version": 1,
                "settings": {},
                "tokens": list(TOKENS),
                "parameters": [],
            }
        )


def test_settings_are_checked() -> None:
    from twolip.baselines.fcn import FCNSettings

    for bad in (
        {"channels": 0},
        {"layers": 0},
        {"steps": 2.5},
        {"batch_size": 0},
        {"learning_rate": 0.0},
        {"stop_loss": float("nan")},
        {"threads": True},
        {"seed": -1},
        {"seed": 2**64},  # torch's Generator takes 64 bits: fit would fail with an overflow
    ):
        with pytest.raises(ValueError, match="FCNSettings"):
            FCNSettings(**bad)
    assert FCNSettings(seed=2**63 - 1).seed == 2**63 - 1


@needs_torch
def test_architecture_is_eight_3x3_convs_with_relu_between() -> None:
    import torch

    demos = _find_the_token([(4, 4)], seed=0)
    policy = _policy(steps=1).fit(demos)
    assert policy.net is not None
    modules = list(policy.net)
    convs = [m for m in modules if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 8 and len(modules) == 15
    for i, m in enumerate(modules):
        assert isinstance(m, torch.nn.Conv2d if i % 2 == 0 else torch.nn.ReLU)
    for conv in convs:
        assert conv.kernel_size == (3, 3) and conv.stride == (1, 1) and conv.padding == (1, 1)
        assert conv.padding_mode == "zeros"
    assert convs[0].in_channels == len(TOKENS) and convs[-1].out_channels == 1
    assert {c.out_channels for c in convs[:-1]} == {32}


@needs_torch
def test_logits_have_the_grid_shape_for_any_size() -> None:
    policy = _policy(**SMALL).fit(_find_the_token([(3, 5), (6, 2)], seed=0))
    for shape in [(1, 1), (3, 5), (7, 2), (2, 9), (12, 12)]:
        codes = np.zeros(shape, dtype=np.int8)
        out = policy.logits(codes)
        assert out.shape == shape and out.dtype == np.float64 and np.isfinite(out).all()
        r, c = policy.act(codes, np.random.default_rng(0))
        assert 0 <= r < shape[0] and 0 <= c < shape[1]


@needs_torch
def test_fit_is_deterministic_per_seed_and_leaves_torch_global_state_alone() -> None:
    import torch

    demos = _find_the_token([(4, 5), (3, 3)], seed=1)
    codes = demos[0].states[0]
    rng_state = torch.random.get_rng_state()
    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    a = _policy(**SMALL, seed=3, batch_size=2).fit(demos)
    b = _policy(**SMALL, seed=3, batch_size=2).fit(demos)
    c = _policy(**SMALL, seed=4, batch_size=2).fit(demos)
    assert np.array_equal(a.logits(codes), b.logits(codes))
    assert a.final_loss == b.final_loss and a.steps_run == b.steps_run
    assert not np.array_equal(a.logits(codes), c.logits(codes))
    assert torch.equal(torch.random.get_rng_state(), rng_state)
    assert torch.get_num_threads() == threads
    assert torch.are_deterministic_algorithms_enabled() == deterministic


@needs_torch
def test_imitates_mixed_shapes_and_transfers_to_unseen_sizes() -> None:
    demos = _find_the_token([(4, 5), (6, 3), (5, 5), (3, 7), (7, 7), (2, 4)] * 2, seed=0)
    policy = _policy(channels=16).fit(demos)
    assert _accuracy(policy, demos) == 1.0
    assert policy.final_loss < 0.01 and policy.training_seconds > 0
    unseen = _find_the_token([(9, 11), (2, 13), (12, 4), (10, 10)] * 3, seed=100)
    assert _accuracy(policy, unseen) >= 0.85


@needs_torch
def test_imitates_twopilenim_demonstrations() -> None:
    from twolip.baselines.fcn import FCNPolicy

    game = get_game("TwoPileNim")
    demos = collect_demonstrations(game, [0, 3, 7])
    policy = FCNPolicy(game.tokens).fit(demos)
    assert policy.num_states == sum(len(d.states) for d in demos)
    assert _accuracy(policy, demos) >= 0.95


@needs_torch
def test_json_round_trip_gives_identical_logits() -> None:
    from twolip.baselines.fcn import FCNPolicy

    policy = _policy(**SMALL).fit(_find_the_token([(4, 4), (2, 6)], seed=4))
    data = json.loads(json.dumps(policy.to_json()))
    back = FCNPolicy.from_json(data)
    assert back.settings == policy.settings and back.tokens == policy.tokens
    assert back.final_loss == policy.final_loss and back.steps_run == policy.steps_run
    for codes in (np.eye(5, dtype=np.int8), np.zeros((3, 8), dtype=np.int8)):
        assert np.array_equal(back.logits(codes), policy.logits(codes))

    with pytest.raises(ModelFileError, match="not an FCN model"):
        FCNPolicy.from_json({"format": "twolip-policy"})
    broken = json.loads(json.dumps(data))
    broken["parameters"][0]["shape"] = [1, 2, 3, 3]
    with pytest.raises(ModelFileError, match="malformed"):
        FCNPolicy.from_json(broken)
    broken = json.loads(json.dumps(data))
    broken["settings"]["layers"] = 3
    with pytest.raises(ModelFileError, match="do not match"):
        FCNPolicy.from_json(broken)


@needs_torch
@pytest.mark.parametrize(
    "stats",
    [{"steps_run": "x"}, {"final_loss": "nan?"}, {"num_states": None}, {"steps_run": 1e400}],
)
def test_malformed_stats_are_a_model_file_error(stats: dict[str, Any]) -> None:
    from twolip.baselines.fcn import FCNPolicy

    policy = _policy(channels=4, steps=1).fit(_find_the_token([(3, 3)], seed=0))
    data = {**policy.to_json(), "stats": stats}
    with pytest.raises(ModelFileError, match="malformed FCN model"):
        FCNPolicy.from_json(data)


@needs_torch
def test_the_largest_seed_fits() -> None:
    policy = _policy(channels=4, steps=1, seed=2**63 - 1)
    assert policy.fit(_find_the_token([(3, 3)], seed=0)).steps_run == 1


@needs_torch
def test_exact_ties_are_broken_uniformly_and_reproducibly_by_the_rng() -> None:
    import torch

    policy = _policy(**SMALL).fit(_find_the_token([(3, 3)], seed=5))
    assert policy.net is not None
    with torch.no_grad():
        for p in policy.net.parameters():
            p.zero_()  # every logit is 0: the whole grid ties
    codes = np.zeros((4, 6), dtype=np.int8)
    picks = []
    for seed in range(40):
        pick = policy.act(codes, np.random.default_rng(seed))
        assert pick == policy.act(codes, np.random.default_rng(seed))
        assert pick == divmod(int(np.random.default_rng(seed).integers(24)), 6)
        picks.append(pick)
    assert len(set(picks)) > 10


@needs_torch
def test_bad_inputs_are_refused_clearly() -> None:
    policy = _policy(**SMALL)
    with pytest.raises(RuntimeError, match="fit"):
        policy.logits(np.zeros((2, 2), dtype=np.int8))
    with pytest.raises(ValueError, match="empty"):
        policy.fit([Demonstration(0, [], [], True)])
    policy.fit(_find_the_token([(3, 3)], seed=6))
    with pytest.raises(InvalidGridError, match="tokens"):
        policy.logits(np.full((2, 2), 2, dtype=np.int8))
    with pytest.raises(InvalidGridError, match="2-D"):
        policy.logits(np.zeros(4, dtype=np.int8))
