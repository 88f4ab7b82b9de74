"""The offline guided proposer: exact split gains, and the loop it drives."""

from __future__ import annotations

import itertools

import numpy as np

from twolip.data import build_dataset, collect_demonstrations
from twolip.features.collisions import find_collisions
from twolip.games import get_game
from twolip.induction.guided import GuidedProposer, _merge_rows, _split_gain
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
