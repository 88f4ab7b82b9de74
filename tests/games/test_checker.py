"""``check_game`` fails a broken game with a message naming the broken property: a game of one
file (FlagRun, from examples/) passes, and each variant that breaks one property fails it."""

from __future__ import annotations

import re
import warnings
from typing import Any, ClassVar

import numpy as np
import pytest

from twolip.errors import GameContractError, InvalidGridError
from twolip.games import Symmetry, check_game, mirror_lr
from twolip.games.checker import GameContractWarning
from twolip.games.grids import Action, CodeGrid
from twolip_flagrun import FlagRun


def _broken(check: str, game: Any, *expected: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GameContractWarning)
        with pytest.raises(GameContractError) as err:
            check_game(game)
    assert err.value.check == check, str(err.value)
    message = str(err.value)
    assert message.startswith("check_game(") and f"): {check}: " in message
    for part in expected:
        assert re.search(part, message), message


def test_the_example_game_passes_by_class_name_and_object() -> None:
    check_game(FlagRun)
    check_game("FlagRun")
    check_game(FlagRun(name="AnyName"))


class RandomStep(FlagRun):
    """The robot sometimes slips: two calls on one click differ."""

    calls = 0

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        type(self).calls += 1
        grid, reward, done = super().step_codes(codes, action)
        if type(self).calls % 3 == 0 and not done:
            grid = codes.copy()
        return grid, reward, done


def test_a_non_deterministic_step_is_refused() -> None:
    _broken("step", RandomStep, "two calls on the same grid and click differ", "deterministic")


class NeverArrives(FlagRun):
    """The expert clicks an empty corner forever."""

    def expert_codes(self, codes: CodeGrid) -> Action:
        return 0, 0


def test_an_expert_that_does_not_finish_is_refused() -> None:
    _broken("expert", NeverArrives, "the expert wins none of the generator.s layouts")


class LateFailure(FlagRun):
    """The generator ignores the expert (its layouts are kept unchecked), and the expert gives
    up when the flag is far."""

    def solves_codes(self, codes: CodeGrid, horizon: int | None = None) -> bool:
        return True

    def expert_codes(self, codes: CodeGrid) -> Action:
        (_, robot), (_, flag) = np.argwhere(codes == 1)[0], np.argwhere(codes == 2)[0]
        if abs(int(flag) - int(robot)) > 3:
            return 0, 0
        return super().expert_codes(codes)


def test_an_expert_that_loses_an_instance_is_named_with_the_instance() -> None:
    _broken("expert", LateFailure, r"does not win canonical instance \d+ within the horizon of 200")


class NoRenaming(FlagRun):
    """Declares the mirror but forgets that the arrows swap in it."""

    symmetries = (Symmetry("flip_lr"),)


class QuarterTurn(FlagRun):
    """Declares a quarter turn the expert does not respect (the arrows stay on the floor)."""

    symmetries = (mirror_lr({"left_arrow": "right_arrow"}), Symmetry("rot90"))


class StuckWhenMoved(NoRenaming):
    """Declares the mirror without the renaming, and its expert refuses a board whose left
    arrow is not in the bottom-left corner (as an expert written for valid states may)."""

    def expert_codes(self, codes: CodeGrid) -> Action:
        if codes[-1, 0] != self.tokens.index("left_arrow"):
            raise InvalidGridError("the left arrow is not in the bottom-left corner")
        return super().expert_codes(codes)


def test_a_false_symmetry_declaration_is_refused() -> None:
    _broken(
        "symmetries",
        NoRenaming,
        "flip_lr is not a symmetry of the expert",
        "canonical",
        "correct its token renaming",
        "expert_options_codes",
    )
    _broken("symmetries", QuarterTurn, "rot90")


def test_an_expert_that_cannot_act_on_a_moved_board_names_the_symmetry_and_the_fix() -> None:
    _broken(
        "symmetries",
        StuckWhenMoved,
        "flip_lr is not a symmetry of the expert: the expert cannot act on",
        "the left arrow is not in the bottom-left corner",
        "correct its token renaming",
    )


class BadSymbols(FlagRun):
    symbols: ClassVar[dict[str, str]] = {"rock": "#", "flag": "#"}


class BadTokens(FlagRun):
    tokens = ("empty", "robot", "flag", "rock", "left arrow", "right_arrow")


class BadRenaming(FlagRun):
    symmetries = (Symmetry("flip_lr", {"left_arrow": "right_arrow"}),)


class MutatingStep(FlagRun):
    """A click on an empty cell leaves a rock in the grid it was given."""

    def step_codes(self, codes: CodeGrid, action: Action) -> tuple[CodeGrid, float, bool]:
        out = super().step_codes(codes, action)
        if codes[action] == 0:
            codes[action] = 3
        return out


class SeedlessGenerator(FlagRun):
    """Draws from the global numpy state instead of the rng it is given."""

    def draw_codes(self, rng: np.random.Generator) -> CodeGrid | None:
        return super().draw_codes(np.random.default_rng(np.random.randint(1 << 30)))


class NoRules(FlagRun):
    rules = " "
    __doc__ = None


@pytest.mark.parametrize(
    ("game", "check", "expected"),
    [
        (BadSymbols, "symbols", "'flag' and 'rock' both print as '#'"),
        (BadTokens, "tokens", "'left arrow' is not a name"),
        (BadRenaming, "symmetries", "renames two tokens to 'right_arrow'"),
        (MutatingStep, "step", "changed its input grid"),
        (SeedlessGenerator, "generator", "two draws with seed 0 differ"),
        (NoRules, "rules", "no rules text"),
    ],
)
def test_each_broken_property_is_named(game: Any, check: str, expected: str) -> None:
    _broken(check, game, re.escape(expected))
