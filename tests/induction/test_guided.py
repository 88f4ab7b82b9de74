"""The offline guided proposer: exact split gains, its library, its search, and the loop."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from twolip.bitpack import pack_rows
from twolip.data import ContrastiveDataset, build_dataset, collect_demonstrations
from twolip.features.collisions import find_collisions
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.parser import parse_program
from twolip.games import Game, get_game
from twolip.induction.guided import (
    GuidedProposer,
    ProgramPool,
    _merge_rows,
    _split_gain,
    is_position_anchor,
)
from twolip.induction.loop import induce_library


def _brute_errors(X: np.ndarray, y: np.ndarray) -> int:
    return round(find_collisions(X, y).r_star * len(y))


def test_split_gain_matches_brute_force_r_star() -> None:
    rng = np.random.default_rng(0)
    for _ in range(30):
        n, m = int(rng.integers(5, 60)), int(rng.integers(1, 12))
        base = rng.random((n, 3)) < 0.5
        y = rng.random(n) < 0.3
        C = rng.random((n, m)) < 0.5
        from twolip.features.collisions import bucket_ids

        bucket_of, _ = bucket_ids(base)
        first, counts = _merge_rows(np.packbits(C, axis=1), y, bucket_of)
        Cm, ym, bm = C[first], y[first], bucket_of[first]
        assert counts.sum() == n
        errors, gini = _split_gain(Cm.astype(np.float32), ym, bm, counts)
        before = _brute_errors(base, y)
        for j in range(m):
            after = _brute_errors(np.concatenate([base, C[:, [j]]], axis=1), y)
            assert errors[j] == before - after
            assert gini[j] >= -1e-9


def test_guided_loop_separates_stopthefall_with_few_features() -> None:
    game = get_game("StopTheFall")
    data = build_dataset(game, collect_demonstrations(game, [0, 1, 2]))
    result = induce_library(game, data, GuidedProposer(pool_size=3000), rounds=10)
    assert result.collisions.r_star == 0.0
    assert result.stopped_because == "no collisions remain"
    assert len(result.library) <= 40
    r_stars = [r.r_star_after for r in result.rounds]
    assert all(b <= a for a, b in itertools.pairwise(r_stars))
    for record in result.rounds:
        if record.accepted:
            assert record.r_star_after < record.r_star_before
    origins = {f.origin for f in result.library}
    assert "initial" in origins
    assert any(o.startswith("guided-") for o in origins)


def _data(task: str, ids: list[int]) -> tuple[Game, ContrastiveDataset]:
    game = get_game(task)
    return game, build_dataset(game, collect_demonstrations(game, ids))


def test_the_initial_library_says_what_is_clicked_and_what_is_present() -> None:
    game, data = _data("CheckmateTactic", [0])
    sources = {f.source for f in GuidedProposer().initial(game, data)}
    values = [repr(t) for t in game.tokens]
    expected = {f"at_action_cell(cell_is_value({v}))" for v in [*values, "None"]}
    expected |= {f"at_cell_with_value({v}, cell_is_value({v}))" for v in [*values, "None"]}
    assert sources == expected
    first20 = {f.source for f in GuidedProposer(initial_programs=20).initial(game, data)}
    assert len(first20) == 20 and first20 != sources


@pytest.mark.parametrize(
    ("text", "anchor"),
    [
        ("at_action_cell(shifted((2, 1), cell_is_value(None)))", True),
        ("at_action_cell(shifted((0, -3), cell_is_value(None)))", True),
        ("at_cell_with_value('empty', shifted((-2, 0), cell_is_value(None)))", True),
        ("at_action_cell(shifted((1, 0), cell_is_value(None)))", False),
        ("at_action_cell(shifted((1, 1), cell_is_value(None)))", False),
        ("at_action_cell(shifted((2, 1), cell_is_value('empty')))", False),
        ("at_action_cell(scanning((0, 1), cell_is_value(None), cell_is_value('token')))", False),
    ],
)
def test_position_anchors(text: str, anchor: bool) -> None:
    assert is_position_anchor(parse_program(text, ["empty", "token"])) is anchor


def test_no_anchor_is_ever_proposed() -> None:
    game, data = _data("CheckmateTactic", list(range(10)))
    proposer = GuidedProposer(screen_particles=1, per_round=2)
    result = induce_library(game, data, proposer, rounds=8)
    assert proposer.pool is not None and proposer.pool.anchored.sum() > 100
    tokens = game.tokens
    assert not any(is_position_anchor(parse_program(f.source, tokens)) for f in result.library)


def test_screening_adds_at_most_per_round_programs_and_keeps_the_acceptance_rule() -> None:
    game, data = _data("StopTheFall", [0, 1, 2])
    plain = induce_library(game, data, GuidedProposer(per_round=2), rounds=4)
    screened = induce_library(game, data, GuidedProposer(per_round=2, screen_particles=1), rounds=4)
    assert all(len(r.proposed) <= 2 for r in plain.rounds)
    assert all(len(r.proposed) <= 4 for r in screened.rounds)
    assert any(len(r.proposed) > 2 for r in screened.rounds)  # screening did add programs
    for record in screened.rounds:
        assert not record.accepted or record.r_star_after < record.r_star_before
    assert len({f.source for f in screened.library}) == len(screened.library)


def test_program_pool_packed_rows_and_columns_agree() -> None:
    game, data = _data("TwoPileNim", [0, 1])
    pool = ProgramPool(300)
    pool.prepare(game, data)
    rows = np.arange(0, len(data), 3, dtype=np.int64)
    full = pool.columns(rows)
    assert full.shape == (len(rows), 300)
    unpacked = np.unpackbits(pool.packed_rows(rows), axis=1, count=300).astype(bool)
    assert np.array_equal(unpacked, full)
    subset = np.array([5, 0, 299], dtype=np.int64)
    assert np.array_equal(pool.columns(rows, subset), full[:, subset])
    # Packed by program, in any order and over several calls (each column transposed once).
    every = pool.columns(np.arange(len(data), dtype=np.int64))
    for asked in ([299, 5, 5], [0, 5, 17, 299], list(range(300))):
        picked = np.asarray(asked, dtype=np.int64)
        by_program = pool.packed_columns(picked)
        assert by_program.shape == (len(data), len(asked))
        assert np.array_equal(by_program.packed, pack_rows(every[:, picked]).T)
    # Bound to another dataset, the pool answers for that dataset.
    _, other = _data("TwoPileNim", [3])
    pool.prepare(game, other)
    evaluator = ProgramEvaluator(pool.programs, game.tokens)
    expected = np.array(
        [
            evaluator.masks(other.states[s])[:, r, c]
            for s, (r, c) in zip(other.state_of, other.cells, strict=True)
        ]
    )
    assert np.array_equal(pool.columns(np.arange(len(other), dtype=np.int64)), expected)


def test_bad_proposer_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="per_round"):
        GuidedProposer(per_round=0)
    with pytest.raises(ValueError, match="screen_particles"):
        GuidedProposer(screen_particles=-1)


def test_a_repair_feature_never_takes_the_id_of_a_refused_initial_one() -> None:
    """Rounds, refusals and the library are keyed by feature id: one id, one feature."""
    from twolip.pipeline import LearnSettings, learn_policy

    result = learn_policy("TwoPileNim", [0], LearnSettings(guided_strategies=("split",)))
    stats = result.policy.to_json()["stats"]
    named: dict[str, str] = {}
    for f in result.policy.library:
        named.setdefault(f.id, f.source)
    for refusal in stats["refused"]:
        fid, name = refusal["feature_id"], refusal["name"]
        assert named.setdefault(fid, name) == name, f"{fid} names two features"
    proposed = [fid for r in stats["rounds"] for fid in r["proposed"]]
    assert proposed and len(set(proposed)) == len(proposed)
    initial = {r["feature_id"] for r in stats["refused"] if r["stage"] == "initial"}
    assert initial and not initial & set(proposed)
