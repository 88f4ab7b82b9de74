"""Program families: the ray family is what it says (brute force on random grids), parses back to
itself, and reaches a guided proposer only through a strategy that names it."""

from __future__ import annotations

import numpy as np
import pytest

from twolip.data import build_dataset, collect_demonstrations
from twolip.errors import InvalidSettingsError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import UNIT_DIRECTIONS, family_programs, ray_programs
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import AtCellWithValue, Scanning, Shifted
from twolip.games import get_game
from twolip.induction.guided import GuidedProposer, ProgramPool
from twolip.induction.strategies import STRATEGIES

TOKENS = ("empty", "agent", "drawn", "star")


def _ray(
    codes: np.ndarray, anchor: int, shift: tuple[int, int], d: tuple[int, int], v: int
) -> bool:
    """Is ``v`` on the line along ``d`` from the cell ``shift`` from the first ``anchor``?"""
    found = np.argwhere(codes == anchor)
    if len(found) == 0:
        return False
    r, c = int(found[0][0]) + shift[0], int(found[0][1]) + shift[1]
    h, w = codes.shape
    while True:
        r, c = r + d[0], c + d[1]
        if not (0 <= r < h and 0 <= c < w):
            return False
        if codes[r, c] == v:
            return True


def test_the_ray_family_is_every_ray_test_once_in_prior_order() -> None:
    programs = ray_programs(TOKENS)
    n = len(TOKENS)
    assert len(programs) == n * len(UNIT_DIRECTIONS) * n * (1 + len(UNIT_DIRECTIONS))
    assert len({p.text for p in programs}) == len(programs)
    priors = [p.log_prior for p in programs]
    assert priors == sorted(priors, reverse=True)
    for p in programs[::37]:
        again = parse_program(p.text, TOKENS)
        assert (again.text, again.log_prior, again.tree) == (p.text, p.log_prior, p.tree)


def test_ray_programs_answer_the_brute_force_on_random_grids() -> None:
    programs = ray_programs(TOKENS)
    evaluator = ProgramEvaluator(programs, TOKENS)
    rng = np.random.default_rng(7)
    for _ in range(6):
        codes = rng.choice(len(TOKENS), size=(int(rng.integers(3, 9)), int(rng.integers(3, 9))))
        codes = codes.astype(np.int64)
        masks = evaluator.masks(codes)
        for i, p in enumerate(programs):
            tree = p.tree
            assert isinstance(tree, AtCellWithValue)
            inner = tree.local_program
            shift = (0, 0)
            if isinstance(inner, Shifted):
                shift, inner = inner.direction, inner.condition
            assert isinstance(inner, Scanning)
            want = _ray(
                codes,
                TOKENS.index(str(tree.value)),
                shift,
                inner.direction,
                TOKENS.index(str(inner.true_condition.value)),  # type: ignore[union-attr]
            )
            assert (masks[i] == want).all(), (p.text, want)


def test_unknown_families_are_refused_when_named() -> None:
    with pytest.raises(InvalidSettingsError, match="unknown program family 'beams'"):
        family_programs(["beams"], TOKENS)
    with pytest.raises(InvalidSettingsError, match="expected one of rays"):
        ProgramPool(100, families=("beams",))


def test_a_family_reaches_only_the_proposers_that_name_it() -> None:
    game = get_game("ReachForTheStar")
    data = build_dataset(game, collect_demonstrations(game, [2]))
    pool = ProgramPool(300, families=("rays",))
    plain = GuidedProposer(initial_programs=300, pool_size=300, pool=pool)
    rays = GuidedProposer(initial_programs=300, pool_size=300, pool=pool, families=("rays",))
    start_plain = [f.source for f in plain.initial(game, data)]
    library = rays.initial(game, data)
    start_rays = [f.source for f in library]
    assert {f.origin for f in library[300:]} == {"rays"}, "shown as the family's in the model"
    grammar = [p.text for p in pool.programs[:300]]
    extra = [p.text for p, f in zip(pool.programs, pool.family_of, strict=True) if f == "rays"]
    assert plain.pool is pool and rays.pool is pool, "one shared pool"
    assert start_plain == grammar
    assert start_rays == grammar + extra
    assert set(extra) <= {p.text for p in ray_programs(game.tokens)}
    assert not set(extra) & set(grammar), "the family adds only programs the prefix lacks"
    assert not plain._usable()[300:].any(), "repair without the family never draws from it"
    assert "rays" in STRATEGIES["screen-map-1000-all"].families
