"""The moved-board check: its moves come from the game's declarations, its refusals name the
move, the state, the click and both verdicts, and on the offline proposer's DSL programs it
refuses under a turn only what the grammar search already drops as a position anchor."""

from __future__ import annotations

import re
import sys
import warnings

import numpy as np
import pytest

from tests.conftest import REPO
from twolip.data import build_dataset, collect_demonstrations
from twolip.errors import GameContractError
from twolip.features.behaviour import BehaviourJudge, expert_clicks
from twolip.features.board_moves import BoardMoveJudge, board_moves
from twolip.features.sandbox import FeatureSandbox
from twolip.features.scan_order import JUDGE_LIMITS
from twolip.games import check_game, get_game
from twolip.games.checker import CheckContext, GameContractWarning, game_checks
from twolip.games.padding import PADDINGS, Padding
from twolip.induction.guided import ProgramPool, is_position_anchor

sys.path.insert(0, str(REPO / "suite" / "src"))
import twolip_suite  # noqa: F401  (registers the suite tasks)


def states_of(task: str, demos: tuple[int, ...] = (0, 1, 2)) -> list[np.ndarray]:
    game = get_game(task)
    return build_dataset(game, collect_demonstrations(game, list(demos))).states


def test_the_moves_are_the_games_declarations() -> None:
    nim = get_game("TwoPileNim")  # the border matters: no padding; a left-right mirror
    assert [m.kind for m in board_moves(nim)] == ["symmetry"]
    apple = get_game("NearestApple")  # padding keeps its rule; all seven turns and mirrors
    kinds = [m.kind for m in board_moves(apple)]
    assert kinds == ["padding"] * len(PADDINGS) + ["symmetry"] * 7
    assert get_game("LowestTower").padding_keeps_rule is False  # towers stand on the floor
    assert [m.kind for m in board_moves(get_game("LowestTower"))] == ["symmetry"]


def test_padding_moves_cells_and_fills_with_the_background() -> None:
    pad = Padding(1, 2, 0, 3)
    codes = np.array([[1, 2], [3, 4]], dtype=np.int8)
    out = pad.grid(codes)
    assert out.shape == (3, 7) and out.dtype == np.int8
    assert out[1:3, 2:4].tolist() == codes.tolist() and out.sum() == codes.sum()
    assert pad.cell((1, 1)) == (2, 3)
    assert "1 row above" in str(pad) and "3 columns on the right" in str(pad)
    with pytest.raises(Exception, match="whole numbers"):
        Padding(-1, 0, 0, 0)


def test_a_refusal_names_the_move_the_state_the_click_and_both_verdicts() -> None:
    judge = BoardMoveJudge(get_game("NearestApple"), states_of("NearestApple"))
    fixed = "def f(s, a):\n    return a[0] == 2\n"
    relation = "def f(s, a):\n    return s[a[0]][a[1]] == 'apple'\n"
    flag, kept = judge.judge([fixed, relation])
    assert kept is None
    assert flag is not None and flag.rule == "moved-board"
    text = str(flag)
    assert "padding with the background" in text and "state" in text
    assert re.search(r"click \(\d+, \d+\) gives (True|False), but the same cell, at", text)
    assert "gives True" in text and "gives False" in text


def test_a_mirror_refuses_verdicts_that_stay_put_and_keeps_left_and_right() -> None:
    judge = BoardMoveJudge(get_game("StopTheFall"), states_of("StopTheFall"))
    fixed = (
        "def f(s, a):\n    key = str(a[0]) + ',' + str(a[1])\n    return key in ('5,3', '6,4')\n"
    )
    left = (
        "def f(s, a):\n    r, c = a\n    return c > 0 and s[r][c - 1] == 'static_token'"
        " and s[r][c] == 'empty'\n"
    )
    flag, kept = judge.judge([fixed, left])
    assert kept is None, kept  # "left of" is no fixed position: the mirror makes it "right of"
    assert flag is not None and "the left-right mirror" in str(flag)
    assert "still gives True" in str(flag)


def test_verdicts_known_from_the_scan_order_check_are_not_run_again() -> None:
    """The moved-board check reuses the verdicts the scan-order check computed on the original
    states: the same flags, with those originals left out of the sandbox's batches (the clicks
    run, counted once per source)."""
    from tests.features.shortcut_corpus import CORPUS

    game = get_game("StopTheFall")
    data = build_dataset(game, collect_demonstrations(game, [0, 1, 2]))
    sources = [c.source for c in CORPUS if c.task == "StopTheFall"]
    both = BehaviourJudge(game, data.states, expert_clicks(data))
    assert both.scan is not None and both.moves is not None
    with FeatureSandbox(JUDGE_LIMITS) as box:
        scanned = both.scan.judge(sources, box)
        rest = [i for i, flag in enumerate(scanned) if flag is None]
        known = [both.known_verdicts(i) for i in rest]
        assert any(known), "the scan-order check ran the sources that scan the grid"
        calls: list[int] = []
        evaluate = box.evaluate

        def counted(srcs: list[str], grids: list[np.ndarray], cells: list[np.ndarray]):  # type: ignore[no-untyped-def]
            calls.append(len(srcs) * sum(len(c) for c in cells))
            return evaluate(srcs, grids, cells)

        box.evaluate = counted  # type: ignore[method-assign]
        reused = both.moves.judge([sources[i] for i in rest], box, known)
        box.evaluate = evaluate  # type: ignore[method-assign]
        fresh = both.moves.judge([sources[i] for i in rest], box)
    assert [str(f) for f in reused] == [str(f) for f in fresh]
    assert any(f is not None for f in fresh) and any(f is None for f in fresh)
    moved_only = sum(len(p.moved_cells) for p in both.moves.probes)
    assert len(rest) * moved_only <= sum(calls) < len(rest) * both.moves.clicks


@pytest.mark.parametrize(
    "task",
    [
        "TwoPileNim",
        "CheckmateTactic",
        "StopTheFall",
        "ReachForTheStar",
        "Chase",
        "LowestTower",
        "NearestApple",
        "KnightHop",
    ],
)
def test_on_dsl_programs_the_turns_refuse_only_position_anchors(task: str) -> None:
    """The grammar has no absolute cell, size or count of the board: under the game's turns and
    mirrors the check refuses nothing the grammar search does not drop already (programs that
    test cells off the grid far from the click, which locate it by its distance to the edge)."""
    game = get_game(task)
    data = build_dataset(game, collect_demonstrations(game, [0, 1, 2]))
    pool = ProgramPool(1500)
    pool.prepare(game, data)
    evaluator = pool._evaluator
    assert evaluator is not None
    judge = BoardMoveJudge(game, data.states, answers=expert_clicks(data))
    flags = judge.judge_masks(evaluator.masks, len(pool.programs))
    turned = [  # refused under a turn or mirror (a padding witness would come first)
        p
        for k, (p, f) in enumerate(zip(pool.programs, flags, strict=True))
        if f is not None and "when the board turns" in str(f)
    ]
    unanchored = [p.text for p in turned if not is_position_anchor(p, game.border_matters)]
    assert not unanchored, unanchored[:5]


def test_check_game_tests_the_padding_declaration() -> None:
    padding = next(c for c in game_checks() if c.name == "padding")
    for task in ("NearestApple", "KnightHop", "LowestTower", "StopTheFall"):
        game = get_game(task)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GameContractWarning)
            padding(game, CheckContext(game))  # holds where declared, skipped where not

    class FloorTower(type(get_game("LowestTower"))):  # type: ignore[misc]
        """LowestTower claiming that padding keeps its rule (it does not: towers stand on the
        floor, and a padded board has empty rows below them)."""

        padding_keeps_rule = True

    with pytest.raises(GameContractError, match="padding") as err:
        check_game(FloorTower())
    assert "padding_keeps_rule = False" in str(err.value)
