"""The oracle DSL: enumeration order and priors, parsing, and the vectorized evaluator checked
cell by cell against the plain per-(state, click) interpreter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import load_ggg
from twolip.errors import FeatureFileError, InvalidGridError
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.parser import parse_program, program_from_tree
from twolip.features.dsl.reference import evaluate_reference
from twolip.features.dsl.syntax import (
    AtActionCell,
    AtCellWithValue,
    CellIsValue,
    LocalProgram,
    Program,
    Scanning,
    Shifted,
    Value,
)
from twolip.games import get_game

STF = get_game("StopTheFall").dsl_tokens
NIM = ("empty", "token")
CHASE = get_game("Chase").dsl_tokens
TOKEN_SETS = [NIM, STF, CHASE]


def brute_check(programs: list[Program], tokens: tuple[str, ...], codes: np.ndarray) -> None:
    """masks == evaluate_reference at every cell (at_cell_with_value: once, then constancy)."""
    masks = ProgramEvaluator(programs, tokens).masks(codes)
    h, w = codes.shape
    assert masks.shape == (len(programs), h, w)
    assert masks.dtype == np.bool_
    grid = np.array(tokens, dtype=object)[codes]
    for i, p in enumerate(programs):
        if isinstance(p.tree, AtCellWithValue):
            want = evaluate_reference(p, grid, (0, 0))
            assert (masks[i] == want).all(), (p.text, want)
            continue
        for r in range(h):
            for c in range(w):
                assert masks[i, r, c] == evaluate_reference(p, grid, (r, c)), (p.text, r, c)


def random_codes(rng: np.random.Generator, n_tokens: int, shape: tuple[int, int]) -> np.ndarray:
    """A random grid that uses only some tokens, so some values are absent."""
    used = rng.choice(n_tokens, size=int(rng.integers(1, n_tokens + 1)), replace=False)
    return used[rng.integers(0, len(used), size=shape)].astype(np.int8)


# ---------------------------------------------------------------------------------- enumeration
def test_first_programs_and_priors() -> None:
    progs = enumerate_programs(STF, 20)
    assert [p.text for p in progs[:7]] == [
        f"at_action_cell(cell_is_value({v!r}))" for v in (*STF, None)
    ]
    assert progs[7].text == "at_cell_with_value('empty', cell_is_value('empty'))"
    n_values = len(STF) + 1
    assert progs[0].log_prior == pytest.approx(math.log(0.5**3 / n_values))
    assert progs[7].log_prior == pytest.approx(math.log(0.5**3 / n_values**2))


def test_enumeration_is_deterministic_sorted_and_counted() -> None:
    progs = enumerate_programs(STF, 2000)
    assert len(progs) == 2000
    assert len({p.text for p in progs}) == 2000
    priors = np.array([p.log_prior for p in progs])
    assert (np.diff(priors) <= 0).all()
    assert [p.text for p in enumerate_programs(list(STF), 2000)] == [p.text for p in progs]
    assert enumerate_programs(STF, 5) == progs[:5]
    assert enumerate_programs(STF, 0) == []


def test_axis_directions_come_before_diagonals() -> None:
    """Directions are (P, 0)...(N, N) with P = 1 at 0.99: a unit diagonal pays 0.99 twice."""
    progs = enumerate_programs(NIM, 200)
    shifted = [p for p in progs if p.text.startswith("at_action_cell(shifted(")]
    dirs = [p.tree.local_program.direction for p in shifted]  # type: ignore[union-attr]
    assert dirs[:12] == [(1, 0)] * 3 + [(0, 1)] * 3 + [(-1, 0)] * 3 + [(0, -1)] * 3
    axis = next(p for p in shifted if p.text.startswith("at_action_cell(shifted((1, 0)"))
    diag = next(p for p in shifted if p.text.startswith("at_action_cell(shifted((1, 1)"))
    assert axis.log_prior - diag.log_prior == pytest.approx(-math.log(0.99))


def test_first_scanning_program_matches_the_original_position() -> None:
    """The reference notes: the first scanning program is #108 for Nim, #1110 with 10 values."""
    nim = enumerate_programs(NIM, 200)
    assert next(i for i, p in enumerate(nim) if "scanning" in p.text) == 108
    ten = enumerate_programs(tuple(f"t{i}" for i in range(9)), 1200)
    assert next(i for i, p in enumerate(ten) if "scanning" in p.text) == 1110


def test_longer_steps_have_the_original_prior() -> None:
    p = parse_program("at_action_cell(shifted((2, -1), cell_is_value(None)))", NIM)
    expected = 0.5 * 0.5 * (1 / 8) * (0.01 * 0.99) * 0.99 * 0.5 / 3
    assert p.log_prior == pytest.approx(math.log(expected))


# ---------------------------------------------------------------------------------- parsing
def test_parse_round_trip() -> None:
    for tokens, n in zip(TOKEN_SETS, (500, 2000, 500), strict=True):
        for p in enumerate_programs(tokens, n):
            q = parse_program(p.text, tokens)
            assert q == p  # same text, tree and bit-identical prior
    text = (
        "at_cell_with_value('agent', scanning((1, 0), cell_is_value('star'), cell_is_value(None)))"
    )
    p = parse_program(text, get_game("ReachForTheStar").dsl_tokens)
    assert p.text == text
    assert p.tree == AtCellWithValue(
        "agent", Scanning((1, 0), CellIsValue("star"), CellIsValue(None))
    )
    spaced = ' at_action_cell( shifted( ( 0 , -1 ) , cell_is_value( "empty" ) ) ) '
    assert (
        parse_program(spaced, NIM).text
        == "at_action_cell(shifted((0, -1), cell_is_value('empty')))"
    )


@pytest.mark.parametrize(
    "text",
    [
        "",
        "at_action_cell(",
        "cell_is_value('empty')",
        "at_action_cell(cell_is_value('lava'))",
        "at_action_cell(cell_is_value(3))",
        "at_action_cell(cell_is_value(empty))",
        "at_action_cell(shifted((0, 0), cell_is_value('empty')))",
        "at_action_cell(shifted((1.0, 0), cell_is_value('empty')))",
        "at_action_cell(shifted((True, 0), cell_is_value('empty')))",
        "at_action_cell(shifted((1, 0, 0), cell_is_value('empty')))",
        "at_action_cell(shifted((999, 0), cell_is_value('empty')))",
        "at_action_cell(shifted((1, 0), shifted((1, 0), cell_is_value('empty'))))",
        "at_action_cell(scanning((1, 0), cell_is_value('empty')))",
        "at_action_cell(cell_is_value(value='empty'))",
        "at_cell_with_value('empty')",
        "at_action_cell(cell_is_value('empty')) + 1",
        "__import__('os').system('true')",
        "at_action_cell(" * 5000 + ")" * 5000,
    ],
)
def test_bad_program_text_raises(text: str) -> None:
    with pytest.raises(FeatureFileError):
        parse_program(text, NIM)


def test_evaluator_rejects_values_outside_its_tokens_and_bad_grids() -> None:
    p = parse_program("at_action_cell(cell_is_value('static_token'))", STF)
    with pytest.raises(FeatureFileError):
        ProgramEvaluator([p], NIM)
    ev = ProgramEvaluator([p], STF)
    with pytest.raises(InvalidGridError):
        ev.masks(np.zeros(3, dtype=np.int8))
    with pytest.raises(InvalidGridError):
        ev.masks(np.full((2, 2), len(STF), dtype=np.int8))


# ---------------------------------------------------------------------------------- evaluation
@pytest.mark.parametrize("tokens", TOKEN_SETS, ids=["nim", "stf", "chase"])
def test_masks_match_reference_on_random_grids(tokens: tuple[str, ...]) -> None:
    rng = np.random.default_rng(len(tokens))
    programs = enumerate_programs(tokens, 2000)
    for shape in [(1, 1), (4, 5), (6, 3)]:
        brute_check(programs, tokens, random_codes(rng, len(tokens), shape))


def test_masks_match_reference_on_real_layouts() -> None:
    for task in ("StopTheFall", "Chase", "TwoPileNim"):
        tokens = get_game(task).dsl_tokens
        programs = enumerate_programs(tokens, 700)
        grid = load_ggg(f"layouts/{task}.json")[0]["grid"]
        codes = np.array([[tokens.index(t) for t in row] for row in grid], dtype=np.int8)
        brute_check(programs, tokens, codes)


def sample_local(rng: np.random.Generator, values: list[Value], depth: int) -> LocalProgram:
    """A random local program biased toward deep nesting, long steps and re-entering scans."""

    def direction() -> tuple[int, int]:
        while True:
            d = (int(rng.integers(-3, 4)), int(rng.integers(-3, 4)))
            if d != (0, 0):
                return d

    def condition(depth: int) -> CellIsValue | Scanning:
        if depth <= 0 or rng.random() < 0.35:
            return CellIsValue(values[int(rng.integers(len(values)))])
        return Scanning(
            direction(), sample_local(rng, values, depth - 1), sample_local(rng, values, depth - 1)
        )

    if rng.random() < 0.5:
        return Shifted(direction(), condition(depth))
    return condition(depth)


def random_programs(rng: np.random.Generator, tokens: tuple[str, ...], n: int) -> list[Program]:
    values: list[Value] = [*tokens, None]
    out = []
    for _ in range(n):
        lp = sample_local(rng, values, 3)
        if rng.random() < 0.3:
            tree: AtActionCell | AtCellWithValue = AtCellWithValue(
                values[int(rng.integers(len(values)))], lp
            )
        else:
            tree = AtActionCell(lp)
        program = program_from_tree(tree, tokens)
        assert parse_program(program.text, tokens) == program
        out.append(program)
    return out


def test_masks_match_reference_on_deep_random_programs() -> None:
    rng = np.random.default_rng(7)
    programs = random_programs(rng, STF, 300)
    for shape in [(5, 7), (2, 9), (8, 1)]:
        codes = random_codes(rng, len(STF), shape)
        codes[rng.random(shape) < 0.6] = 0  # mostly empty, so scans travel
        brute_check(programs, STF, codes)


def test_scan_timeout_and_reentry_on_large_grids() -> None:
    """Scans give up after 50 steps; a scan that starts off the grid may walk back onto it."""
    texts = [
        "at_action_cell(scanning((1, 0), cell_is_value('token'), cell_is_value(None)))",
        "at_action_cell(scanning((-1, 0), cell_is_value('token'), cell_is_value('empty')))",
        "at_action_cell(scanning((1, 1), cell_is_value('token'), cell_is_value(None)))",
        "at_action_cell(scanning((0, -1), cell_is_value(None), cell_is_value('token')))",
        "at_action_cell(scanning((2, 0), cell_is_value('token'), cell_is_value(None)))",
        "at_action_cell(scanning((0, 1), scanning((0, -1), cell_is_value('token'), "
        "cell_is_value(None)), cell_is_value('token')))",
        "at_action_cell(shifted((-1, 0), scanning((1, 0), cell_is_value('token'), "
        "shifted((1, 0), cell_is_value(None)))))",
        "at_action_cell(scanning((1, 0), scanning((1, 1), cell_is_value('token'), "
        "cell_is_value(None)), cell_is_value(None)))",
        "at_cell_with_value('token', scanning((-1, 0), cell_is_value(None), cell_is_value('token')))",
    ]
    programs = [parse_program(t, NIM) for t in texts]
    rng = np.random.default_rng(3)
    grids = [np.zeros((64, 3), dtype=np.int8), np.zeros((3, 64), dtype=np.int8)]
    grids[0][60, :] = 1  # 60 rows below row 0: beyond the timeout, within it from row 10
    grids[1][:, 55] = 1
    big = (rng.random((64, 64)) < 0.01).astype(np.int8)
    big[63, 63] = 1
    for codes in grids:
        brute_check(programs, NIM, codes)
    masks = ProgramEvaluator(programs, NIM).masks(big)
    grid = np.array(NIM, dtype=object)[big]
    cells = [(0, 0), (63, 63), (0, 63), (63, 0), (12, 0)]
    cells += [(int(r), int(c)) for r, c in rng.integers(0, 64, (40, 2))]
    for i, p in enumerate(programs):
        for r, c in cells:
            assert masks[i, r, c] == evaluate_reference(p, grid, (r, c)), (p.text, r, c)
    column = ProgramEvaluator(programs[:1], NIM).masks(grids[0])[0, :, 0]
    assert not column[:10].any()
    assert column[10:60].all()


def test_empty_program_list() -> None:
    assert ProgramEvaluator([], NIM).masks(np.zeros((3, 4), dtype=np.int8)).shape == (0, 3, 4)
