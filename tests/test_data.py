"""The contrastive dataset: positives, negatives, equivalent clicks, weights, demo draws."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.data import (
    DatasetSettings,
    build_dataset,
    choose_demonstrations,
    collect_demonstrations,
    mirrored_demonstration,
    moved_demonstration,
)
from twolip.errors import InvalidSettingsError
from twolip.games import Symmetry, get_game, mirror_lr, task_names
from twolip.games.symmetry import TRANSFORMS
from twolip.splits import TRAIN_POOL


def test_choose_demonstrations_is_seeded_and_in_pool() -> None:
    a = choose_demonstrations(3, seed=1)
    assert a == choose_demonstrations(3, seed=1)
    assert len(set(a)) == 3 and set(a) <= set(TRAIN_POOL)
    assert choose_demonstrations(10, seed=5) == list(range(10))
    assert len({tuple(choose_demonstrations(3, seed=s)) for s in range(10)}) > 1
    with pytest.raises(ValueError):
        choose_demonstrations(0, seed=0)
    with pytest.raises(ValueError):
        choose_demonstrations(11, seed=0)


def test_demonstrations_are_expert_rollouts() -> None:
    game = get_game("StopTheFall")
    (demo,) = collect_demonstrations(game, [1])
    assert demo.success and demo.instance_id == 1
    assert len(demo.states) == len(demo.actions) == 7  # RULES.md: 7 expert steps on instance 1
    for s, a in zip(demo.states, demo.actions, strict=True):
        assert game.expert_codes(s) == a


def test_all_cells_dataset_has_one_positive_per_state() -> None:
    game = get_game("StopTheFall")
    demos = collect_demonstrations(game, [0, 1])
    data = build_dataset(game, demos, equivalent="negative")
    n_states = sum(len(d.actions) for d in demos)
    assert len(data.states) == n_states
    assert data.num_positive == n_states
    assert len(data) == sum(s.size for s in data.states)
    for s, codes in enumerate(data.states):
        rows = data.rows_of_state(s)
        cells = {tuple(c) for c in data.cells[rows]}
        assert len(cells) == codes.size, "every cell exactly once"
        (pos,) = rows[data.y[rows]]
        assert tuple(data.cells[pos]) == game.expert_codes(codes)


def test_equivalent_clicks_are_dropped_in_chase() -> None:
    game = get_game("Chase")
    demos = collect_demonstrations(game, [0])
    dropped = build_dataset(game, demos)
    naive = build_dataset(game, demos, equivalent="negative")
    assert dropped.equivalent_dropped > 0
    assert len(naive) - len(dropped) == dropped.equivalent_dropped
    # every wall click is the same "wait" as the expert's (0, 0): none of them is a negative
    wall = game.code["wall"]
    for s, codes in enumerate(dropped.states):
        if game.expert_codes(codes) != (0, 0):
            continue
        rows = dropped.rows_of_state(s)
        neg = rows[~dropped.y[rows]]
        cells = dropped.cells[neg]
        assert not (codes[cells[:, 0], cells[:, 1]] == wall).any()
    positive = build_dataset(game, demos, equivalent="positive")
    assert positive.num_positive == dropped.num_positive + dropped.equivalent_dropped


def test_sampled_negatives_mix_local_same_token_and_random() -> None:
    game = get_game("ReachForTheStar")
    demos = collect_demonstrations(game, [0])
    with pytest.raises(ValueError, match="Generator"):
        build_dataset(game, demos, negatives="sampled")
    a = build_dataset(
        game, demos, negatives="sampled", num_negatives=40, rng=np.random.default_rng(3)
    )
    b = build_dataset(
        game, demos, negatives="sampled", num_negatives=40, rng=np.random.default_rng(3)
    )
    assert (a.cells == b.cells).all()
    for s in range(len(a.states)):
        rows = a.rows_of_state(s)
        assert a.y[rows].sum() >= 1
        assert (~a.y[rows]).sum() <= 40
        assert len({tuple(c) for c in a.cells[rows]}) == len(rows), "no cell twice"


def test_state_balanced_weights_sum_to_one_per_side() -> None:
    game = get_game("TwoPileNim")
    data = build_dataset(game, collect_demonstrations(game, [0, 1]), weights="state-balanced")
    for s in range(len(data.states)):
        rows = data.rows_of_state(s)
        pos, neg = rows[data.y[rows]], rows[~data.y[rows]]
        assert data.w[pos].sum() == pytest.approx(1.0)
        if len(neg):
            assert data.w[neg].sum() == pytest.approx(1.0)


def test_the_mirror_swaps_the_tokens_the_game_declares_and_nothing_else() -> None:
    chase = get_game("Chase")
    mirror = chase.symmetry("flip_lr")
    assert mirror is not None
    codes = mirror.code_map(chase.tokens)
    named = {chase.tokens[i]: chase.tokens[int(c)] for i, c in enumerate(codes)}
    assert named["left_arrow"] == "right_arrow" and named["right_arrow"] == "left_arrow"
    assert all(named[t] == t for t in chase.tokens if "left" not in t and "right" not in t)
    assert (codes[codes] == np.arange(len(chase.tokens))).all(), (
        "twice in the mirror is the original"
    )
    assert (mirror_lr().code_map(["empty", "left_only"]) == [0, 1]).all(), "undeclared: itself"


@pytest.mark.parametrize("task", [t for t in task_names() if get_game(t).mirror_symmetric])
def test_the_expert_acts_on_a_mirrored_state_as_the_mirror_of_its_action(task: str) -> None:
    """What a game's declared mirror promises, and what makes a mirrored demonstration another
    demonstration of the same expert: its click leads where one of the expert's own right
    clicks on the mirrored state leads (Chase's "wait" may be mirrored onto another wall cell,
    a click with the same outcome; a game with several right clicks lists them)."""
    game = get_game(task)
    mirror = game.symmetry("flip_lr")
    assert mirror is not None
    demos = collect_demonstrations(game, range(0, 20, 3))
    for demo in demos:
        seen = mirrored_demonstration(game, demo)
        assert seen.instance_id == demo.instance_id and len(seen.states) == len(demo.states)
        for original, state, action in zip(demo.states, seen.states, seen.actions, strict=True):
            assert (state == mirror.code_map(game.tokens)[original[:, ::-1]]).all()
            options = [tuple(o) for o in game.expert_options_codes(state)]
            outcome = game.step_codes(state, action)[0].tolist()
            assert any(game.step_codes(state, o)[0].tolist() == outcome for o in options), (
                task,
                options,
                action,
            )


@pytest.mark.parametrize("transform", TRANSFORMS)
def test_a_moved_demonstration_moves_every_click_with_its_cell(transform: str) -> None:
    game = get_game("ReachForTheStar")
    demo = collect_demonstrations(game, [2])[0]
    sym = Symmetry(transform, {"left_arrow": "right_arrow", "right_arrow": "left_arrow"})  # type: ignore[arg-type]
    moved = moved_demonstration(game, demo, sym)
    for state, action, new, new_action in zip(
        demo.states, demo.actions, moved.states, moved.actions, strict=True
    ):
        marked = np.zeros(state.shape, dtype=np.int8)
        marked[action] = 1
        assert sym.grid(marked, np.arange(2))[new_action] == 1
        token = game.tokens[state[action]]
        assert game.tokens[new[new_action]] == sym.rename.get(token, token)


def test_a_mirrored_dataset_adds_each_demonstration_seen_in_a_mirror() -> None:
    game = get_game("ReachForTheStar")
    demos = collect_demonstrations(game, [1, 4])
    plain = DatasetSettings().build(game, demos, seed=0)
    both = DatasetSettings(mirror=True).build(game, demos, seed=0)
    n = len(plain.states)
    assert len(both.states) == 2 * n and both.num_positive == 2 * plain.num_positive
    assert sorted(set(both.state_demo.tolist())) == [0, 1, 2, 3]
    first = both.rows_of_state(n)[0]  # the first state of the first mirrored demonstration
    r, c = both.cells[first]
    assert both.y[first] and (r, c) == (
        demos[0].actions[0][0],
        both.states[n].shape[1] - 1 - demos[0].actions[0][1],
    )
    assert "mirror" not in DatasetSettings().to_json()
    assert DatasetSettings(mirror=True).to_json()["mirror"] is True


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"negatives": "All"}, "negatives must be one of all, sampled, got 'All'"),
        ({"weights": "bogus"}, "weights must be one of uniform, state-balanced"),
        ({"equivalent": "bogus"}, "equivalent must be one of drop, positive, negative"),
        (
            {"negatives": "sampled", "num_negatives": -5},
            "num_negatives must be an integer in 1..10000",
        ),
        ({"negatives": "sampled", "num_negatives": 2.5}, "num_negatives must be an integer in 1"),
    ],
)
def test_dataset_settings_outside_their_choices_are_refused(
    settings: dict[str, object], match: str
) -> None:
    """A misspelt mode used to fall through to another one (``"All"`` sampled 40 negatives and
    recorded ``"All"``); now it is refused by name."""
    game = get_game("Chase")
    demos = collect_demonstrations(game, [0])
    with pytest.raises(InvalidSettingsError, match=match):
        DatasetSettings(**settings).build(game, demos, seed=0)  # type: ignore[arg-type]
    with pytest.raises(InvalidSettingsError, match=match):
        build_dataset(game, demos, rng=np.random.default_rng(0), **settings)  # type: ignore[arg-type]


@pytest.mark.parametrize("ids", [[3, 3], [0, 1, 0], [1.5], [True], [-1]])
def test_demonstration_ids_are_distinct_canonical_instances(ids: list[object]) -> None:
    """A repeated demonstration would count twice in the likelihood and sit on both sides of a
    held-out fold; a fraction or a bool is no instance."""
    game = get_game("TwoPileNim")
    with pytest.raises(InvalidSettingsError, match=r"listed twice|demonstration id|no canonical"):
        collect_demonstrations(game, ids)  # type: ignore[arg-type]
