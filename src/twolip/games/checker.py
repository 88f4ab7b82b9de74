"""The game contract, checked: :func:`check_game` runs every check of :func:`game_checks` on a game.

Each check tests one property that the rest of twolip relies on and raises
:class:`~twolip.errors.GameContractError` naming it, with what was expected and how to fix it:
declarations (tokens, symbols, styles, symmetries, horizon), canonical instances, the generator,
``step`` (pure, deterministic, well typed), the expert (deterministic, winning within the
horizon on canonical and generated instances), the declared symmetries (the expert's click maps
under each), padding where it keeps the rule (likewise), and the gymnasium environment checker. Advisory findings are warnings
(:class:`GameContractWarning`). The project runs the same checks on every registered game.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from twolip.errors import GameContractError, GenerationError, TwolipError
from twolip.games.base import Game
from twolip.games.grids import MAX_SIDE, CodeGrid
from twolip.games.padding import PADDINGS
from twolip.games.rollout import Rollout, rollout_codes
from twolip.games.sprites import Sprite
from twolip.games.symmetry import Symmetry

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
MIN_CANONICAL = 20
"""Canonical instances the experiments need: 0-9 to demonstrate, 10-19 to test."""


class GameContractWarning(UserWarning):
    """An advisory finding of :func:`check_game` (the game works, but something is odd)."""


@dataclass(frozen=True)
class GameCheck:
    """One property of the contract: ``run(game, context)`` raises when it is broken."""

    name: str
    run: Callable[[Game, CheckContext], None]

    def __call__(self, game: Game, context: CheckContext | None = None) -> None:
        self.run(game, context or CheckContext(game))


class CheckContext:
    """What the checks share for one game: the instances they play and the expert's rollouts
    (computed once, on first use)."""

    def __init__(self, game: Game, generated: int = 20, seed: int = 0) -> None:
        self.game = game
        self.generated = generated
        self.seed = seed
        self._canonical: list[CodeGrid] | None = None
        self._drawn: list[CodeGrid] | None = None
        self._rollouts: list[tuple[str, Rollout]] | None = None

    def canonical(self) -> list[CodeGrid]:
        if self._canonical is None:
            self._canonical = _call(self.game, "canonical", "", self.game.canonical_codes)
        return self._canonical

    def drawn(self) -> list[CodeGrid]:
        if self._drawn is None:
            rng = np.random.default_rng(self.seed)
            self._drawn = _call(
                self.game, "generator", "", self.game.generate_codes, self.generated, rng
            )
        return self._drawn

    def rollouts(self) -> list[tuple[str, Rollout]]:
        """The expert's rollout on every canonical and generated instance, each named."""
        if self._rollouts is None:
            game = self.game
            named = [(f"canonical instance {i}", c) for i, c in enumerate(self.canonical())]
            named += [
                (f"generated instance {i} (seed {self.seed})", c)
                for i, c in enumerate(self.drawn())
            ]
            out = []
            for where, codes in named:
                ro = _call(
                    game,
                    "expert",
                    where,
                    rollout_codes,
                    game,
                    codes,
                    game.expert_codes,
                    game.horizon,
                )
                out.append((where, ro))
            self._rollouts = out
        return self._rollouts


def _fail(game: Game, check: str, message: str) -> GameContractError:
    return GameContractError(check, f"check_game({game.name}): {check}: {message}")


def _call(game: Game, check: str, where: str, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)``, an exception it raises (on ``where``) reported as the broken ``check``."""
    try:
        return fn(*args)
    except GameContractError:
        raise
    except GenerationError as exc:  # the generator draws, the expert wins none of them
        raise _fail(
            game,
            "expert",
            f"the expert wins none of the generator's layouts ({exc}); fix the expert, or the "
            "generator so it draws winnable layouts",
        ) from exc
    except Exception as exc:
        at = f" on {where}" if where else ""
        raise _fail(game, check, f"raised {type(exc).__name__}{at}: {exc}") from exc


# ------------------------------------------------------------------------------ declarations
def _check_tokens(game: Game, ctx: CheckContext) -> None:
    tokens = getattr(type(game), "tokens", None)
    if not isinstance(tokens, tuple) or not tokens:
        raise _fail(
            game, "tokens", f"expected a non-empty tuple of token names, got {tokens!r:.80}"
        )
    for t in tokens:
        if not isinstance(t, str) or not _TOKEN.fullmatch(t):
            raise _fail(
                game,
                "tokens",
                f"token {t!r:.40} is not a name of letters, digits and '_' (not starting with "
                "a digit); programs and prompts quote tokens by name",
            )
    if len(set(tokens)) != len(tokens):
        twice = sorted({t for t in tokens if tokens.count(t) > 1})
        raise _fail(game, "tokens", f"token {twice[0]!r} is listed twice; names must be unique")
    if len(tokens) > 127:
        raise _fail(game, "tokens", f"{len(tokens)} tokens; at most 127 fit the int8 codes")
    for tok, bounds in game.required_pieces.items():
        if tok not in game.code:
            raise _fail(game, "tokens", f"required_pieces names {tok!r}, which is not a token")
        if not (isinstance(bounds, tuple) and len(bounds) == 2):
            raise _fail(game, "tokens", f"required_pieces[{tok!r}] must be (min, max or None)")
    if game.dsl_values is not None and not set(game.dsl_values) <= set(tokens):
        raise _fail(game, "tokens", "dsl_values names tokens the game does not have")


def _check_symbols(game: Game, ctx: CheckContext) -> None:
    unknown = sorted(set(type(game).symbols) - set(game.tokens))
    if unknown:
        raise _fail(game, "symbols", f"symbols names {unknown[0]!r}, which is not a token")
    chars = [game.symbol(t) for t in game.tokens]
    for t, ch in zip(game.tokens, chars, strict=True):
        if not (isinstance(ch, str) and len(ch) == 1 and ch.isprintable() and not ch.isspace()):
            raise _fail(
                game, "symbols", f"the symbol of {t!r} is {ch!r}; expected one printable character"
            )
    if len(set(chars)) != len(chars):
        twice = sorted({c for c in chars if chars.count(c) > 1})[0]
        names = [t for t, c in zip(game.tokens, chars, strict=True) if c == twice]
        raise _fail(
            game,
            "symbols",
            f"{names[0]!r} and {names[1]!r} both print as {twice!r}; give each token its own symbol",
        )
    grid = ctx.canonical()[0]
    text = game.to_text(grid)
    legend = game.legend()
    back = [[legend[ch] for ch in line] for line in text.splitlines()]
    if back != game.decode(grid).tolist():
        raise _fail(game, "symbols", "to_text() and legend() do not read back the grid")


def _check_styles(game: Game, ctx: CheckContext) -> None:
    styles = type(game).styles
    unknown = sorted(set(styles) - set(game.tokens))
    if unknown:
        raise _fail(game, "styles", f"styles names {unknown[0]!r}, which is not a token")
    for tok, style in styles.items():
        if not isinstance(style, Sprite):
            raise _fail(
                game,
                "styles",
                f"the style of {tok!r} is a {type(style).__name__}; expected a "
                "twolip.games.Sprite (e.g. Sprite.of('circle', '#d8261b'))",
            )
    seen: dict[bytes, str] = {}
    for tok in game.tokens:
        img = _call(game, "styles", f"token {tok!r}", game.sprite, tok)
        key = img.tobytes()
        if key in seen:
            warnings.warn(
                f"check_game({game.name}): {tok!r} and {seen[key]!r} look alike in pictures",
                GameContractWarning,
                stacklevel=3,
            )
        seen[key] = tok
    img = _call(game, "styles", "canonical instance 0", game.render, ctx.canonical()[0], (0, 0))
    h, w = ctx.canonical()[0].shape
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[0] % h or img.shape[1] % w:
        raise _fail(game, "styles", f"render() gave a {img.dtype} array of shape {img.shape}")


def _check_declarations(game: Game, ctx: CheckContext) -> None:
    if not isinstance(game.horizon, int) or isinstance(game.horizon, bool) or game.horizon < 1:
        raise _fail(game, "horizon", f"expected a whole number of steps >= 1, got {game.horizon!r}")
    if not isinstance(game.rules, str) or not game.rules.strip():
        raise _fail(
            game,
            "rules",
            "the game has no rules text; set rules = '...' (or a class docstring): docs and "
            "LLM prompts describe the game with it",
        )
    seen: set[str] = set()
    for sym in game.symmetries:
        if not isinstance(sym, Symmetry):
            raise _fail(
                game,
                "symmetries",
                f"expected twolip.games.Symmetry objects, got {type(sym).__name__}",
            )
        if sym.transform in seen:
            raise _fail(game, "symmetries", f"{sym.transform} is declared twice")
        seen.add(sym.transform)
        problems = sym.problems(game.tokens)
        if problems:
            raise _fail(game, "symmetries", problems[0])


# ------------------------------------------------------------------------------ instances
def _check_grid(game: Game, check: str, codes: Any, where: str) -> None:
    if not isinstance(codes, np.ndarray) or codes.dtype != np.int8 or codes.ndim != 2:
        kind = (
            f"{codes.dtype} array of shape {codes.shape}"
            if isinstance(codes, np.ndarray)
            else type(codes).__name__
        )
        raise _fail(game, check, f"{where} is a {kind}; expected a 2-D int8 code grid")
    if codes.size == 0 or max(codes.shape) > MAX_SIDE:
        raise _fail(game, check, f"{where} is {codes.shape}; sides must be 1..{MAX_SIDE}")
    if codes.min() < 0 or codes.max() >= len(game.tokens):
        raise _fail(game, check, f"{where} holds codes outside 0..{len(game.tokens) - 1}")
    problems = game.check_pieces(codes)
    if problems:
        raise _fail(game, check, f"{where} is not a valid state: {'; '.join(problems)}")


def _check_canonical(game: Game, ctx: CheckContext) -> None:
    grids = ctx.canonical()
    if not isinstance(grids, list) or len(grids) < MIN_CANONICAL:
        n = len(grids) if isinstance(grids, list) else type(grids).__name__
        raise _fail(
            game,
            "canonical",
            f"canonical_codes() gave {n}; expected a list of at least {MIN_CANONICAL} grids "
            "(0-9 demonstrate, 10-19 test)",
        )
    for i, codes in enumerate(grids):
        _check_grid(game, "canonical", codes, f"canonical instance {i}")
    again = game.canonical_codes()
    if any(not np.array_equal(a, b) for a, b in zip(grids, again, strict=True)):
        raise _fail(game, "canonical", "canonical_codes() differs between two calls")
    if again[0].flags.writeable:
        again[0][0, 0] = (int(again[0][0, 0]) + 1) % len(game.tokens)
    if not np.array_equal(game.canonical_codes()[0], grids[0]):
        raise _fail(
            game, "canonical", "changing a returned grid changed the next call's: return copies"
        )


def _check_generator(game: Game, ctx: CheckContext) -> None:
    first = ctx.drawn()
    for i, codes in enumerate(first):
        _check_grid(game, "generator", codes, f"generated instance {i}")
    again = game.generate_codes(ctx.generated, np.random.default_rng(ctx.seed))
    if len(again) != len(first) or any(
        a.shape != b.shape or not np.array_equal(a, b) for a, b in zip(first, again, strict=True)
    ):
        raise _fail(
            game,
            "generator",
            f"two draws with seed {ctx.seed} differ; draw_codes must take all its randomness "
            "from the rng it is given",
        )
    other = game.generate_codes(ctx.generated, np.random.default_rng(ctx.seed + 1))
    if all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(first, other, strict=True)):
        warnings.warn(
            f"check_game({game.name}): seeds {ctx.seed} and {ctx.seed + 1} draw the same "
            "instances; does draw_codes use its rng?",
            GameContractWarning,
            stacklevel=3,
        )
    if game.draws_sizes:
        lo, hi = game.side_range((1, 2))
        try:
            sized = game.generate_codes(5, np.random.default_rng(ctx.seed), (1, 2))
        except GenerationError as exc:
            raise _fail(game, "generator", f"scale (1, 2): {exc}") from None
        for i, codes in enumerate(sized):
            _check_grid(game, "generator", codes, f"scaled instance {i}")
            if not lo <= max(codes.shape) <= hi:
                raise _fail(
                    game, "generator", f"scaled instance {i} is {codes.shape}, not {lo}..{hi}"
                )


# ------------------------------------------------------------------------------ dynamics
def _check_step(game: Game, ctx: CheckContext) -> None:
    rng = np.random.default_rng(ctx.seed)
    starts = [*ctx.canonical()[:5], *ctx.drawn()[:5]]
    for k, start in enumerate(starts):
        codes = start
        for t in range(30):
            h, w = codes.shape
            action = (int(rng.integers(h)), int(rng.integers(w)))
            where = f"start {k}, random click {t} at {action}"
            before = codes.copy()
            try:
                out = game.step_codes(codes, action)
            except TwolipError:  # a state the game refuses with its own typed error
                break
            except Exception as exc:
                raise _fail(game, "step", f"raised {type(exc).__name__} ({where}): {exc}") from exc
            if not np.array_equal(codes, before):
                raise _fail(game, "step", f"step_codes changed its input grid ({where})")
            if not (isinstance(out, tuple) and len(out) == 3):
                raise _fail(game, "step", f"expected (grid, reward, done), got {out!r:.80}")
            nxt, reward, done = out
            if nxt is codes:
                raise _fail(game, "step", f"step_codes returned its input grid ({where})")
            if not isinstance(reward, float) or not isinstance(done, bool):
                raise _fail(
                    game,
                    "step",
                    f"expected a float reward and a bool done, got {type(reward).__name__} and "
                    f"{type(done).__name__} ({where})",
                )
            if not isinstance(nxt, np.ndarray) or nxt.dtype != np.int8 or nxt.shape != codes.shape:
                raise _fail(
                    game, "step", f"the next grid is not an int8 grid of shape {codes.shape}"
                )
            for _ in range(2):
                nxt2, reward2, done2 = game.step_codes(before, action)
                if not (np.array_equal(nxt, nxt2) and reward == reward2 and done == done2):
                    raise _fail(
                        game,
                        "step",
                        f"two calls on the same grid and click differ ({where}); step must be "
                        "deterministic (no random numbers, no state kept between calls)",
                    )
            if done:
                break
            _check_grid(game, "step", nxt, f"the state after {where}")
            codes = nxt


def _check_expert(game: Game, ctx: CheckContext) -> None:
    for where, ro in ctx.rollouts():
        for t, state in enumerate(ro.states[:-1]):
            again = _call(game, "expert", where, game.expert_codes, state)
            if tuple(again) != tuple(ro.actions[t]):
                raise _fail(
                    game,
                    "expert",
                    f"two calls on step {t} of {where} give {tuple(ro.actions[t])} and "
                    f"{tuple(again)}; the expert must be deterministic",
                )
            options = _call(game, "expert", where, game.expert_options_codes, state)
            if not options or tuple(options[0]) != tuple(ro.actions[t]):
                raise _fail(
                    game,
                    "expert",
                    f"expert_options_codes on step {t} of {where} gives {options!r:.80}; "
                    f"expected a list starting with the expert's click {tuple(ro.actions[t])}",
                )
        if not ro.success:
            raise _fail(
                game,
                "expert",
                f"the expert does not win {where} within the horizon of {game.horizon} steps "
                f"(it made {ro.num_steps} clicks"
                + (
                    ", the last ending the game without a reward)"
                    if ro.dones[-1:] == [True]
                    else ")"
                )
                + "; fix the expert, or the generator so it draws only winnable layouts",
            )
        solved = _call(game, "expert", where, game.solves_codes, ro.states[0], game.horizon)
        if not solved:
            raise _fail(game, "expert", f"solves_codes() says no on {where}, which the expert wins")


def _check_symmetries(game: Game, ctx: CheckContext) -> None:
    """On the canonical instances (where demonstrations come from) a broken symmetry is an
    error; on generated ones only a warning, naming the first state it breaks on."""
    for sym in game.symmetries:
        code_map = sym.code_map(game.tokens)
        fix = (
            f"drop {sym.transform} from symmetries, or correct its token renaming; if the "
            "expert picks one of several equally good clicks, list them all in "
            "expert_options_codes"
        )
        move = _BoardMove(
            f"{sym.transform} is not a symmetry of the expert",
            str(sym),
            partial(sym.grid, code_map=code_map),
            sym.cell,
            fix,
        )
        _check_move(game, ctx, "symmetries", move)


def _check_padding(game: Game, ctx: CheckContext) -> None:
    """Where padding keeps the rule (declared, or the border does not matter), the expert clicks
    the moved cell of its own click on every padded state; canonical breaks are errors."""
    if not game.keeps_rule_when_padded:
        return
    declared = "padding_keeps_rule = True" if game.padding_keeps_rule else "border_matters = False"
    fix = (
        "set padding_keeps_rule = False (or border_matters = True) if the border or the board's "
        f"size is part of the rule; the game declares {declared}"
    )
    for pad in PADDINGS:
        move = _BoardMove("padding does not keep the rule", str(pad), pad.grid, pad.cell, fix)
        _check_move(game, ctx, "padding", move)


@dataclass(frozen=True)
class _BoardMove:
    """A declared way of moving a state, as :func:`_first_break` tests it."""

    broken: str
    """What a break means, to open the message."""
    name: str
    grid: Callable[[CodeGrid], CodeGrid]
    cell: Callable[[tuple[int, int], tuple[int, ...]], tuple[int, int]]
    fix: str


def _check_move(game: Game, ctx: CheckContext, check: str, move: _BoardMove) -> None:
    for where, ro in ctx.rollouts():
        broken = _first_break(game, move, where, ro)
        if broken is None:
            continue
        if where.startswith("canonical"):
            raise _fail(game, check, broken)
        warnings.warn(
            f"check_game({game.name}): {check}: {broken} (it holds on every canonical instance)",
            GameContractWarning,
            stacklevel=4,
        )
        break


def _first_break(game: Game, move: _BoardMove, where: str, ro: Rollout) -> str | None:
    """Why ``move`` fails on the expert's rollout ``ro``, or None where it holds throughout."""
    for t, (state, action) in enumerate(zip(ro.states, ro.actions, strict=False)):
        moved = move.grid(state)
        if max(moved.shape) > MAX_SIDE:
            continue
        problems = game.check_pieces(moved)
        if problems:
            return f"{move.name} of step {t} of {where} is not a valid state: {'; '.join(problems)}"
        mapped = move.cell((int(action[0]), int(action[1])), state.shape)
        try:
            options = [(int(r), int(c)) for r, c in game.expert_options_codes(moved)]
        except TwolipError as exc:
            return (
                f"{move.broken}: the expert cannot act on {move.name} of step {t} of {where} "
                f"({exc}); {move.fix}"
            )
        if mapped in options or any(_same_outcome(game, moved, o, mapped) for o in options):
            continue
        shown = options[0] if len(options) == 1 else f"one of {options[:6]}"
        return (
            f"{move.broken}: at step {t} of {where} it clicks {tuple(action)}, but on "
            f"{move.name} of that state it clicks {shown}, not {mapped} (or a click of the "
            f"same outcome); {move.fix}"
        )
    return None


def _same_outcome(game: Game, codes: CodeGrid, a: tuple[int, int], b: tuple[int, int]) -> bool:
    try:
        one, r1, d1 = game.step_codes(codes, a)
        two, r2, d2 = game.step_codes(codes, b)
    except TwolipError:
        return False
    return r1 == r2 and d1 == d2 and np.array_equal(one, two)


def _check_gymnasium(game: Game, ctx: CheckContext) -> None:
    from gymnasium.utils.env_checker import check_env

    from twolip.games.env import GridGameEnv

    env = _call(game, "gymnasium", "", partial(GridGameEnv, game=game, instance=0))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _call(
            game,
            "gymnasium",
            "",
            partial(check_env, env, skip_render_check=True, skip_close_check=True),
        )
    for w in caught:
        warnings.warn(
            f"check_game({game.name}): gymnasium: {w.message}", GameContractWarning, stacklevel=3
        )


_CHECKS = (
    GameCheck("tokens", _check_tokens),
    GameCheck("declarations", _check_declarations),
    GameCheck("canonical", _check_canonical),
    GameCheck("symbols", _check_symbols),
    GameCheck("styles", _check_styles),
    GameCheck("generator", _check_generator),
    GameCheck("step", _check_step),
    GameCheck("expert", _check_expert),
    GameCheck("symmetries", _check_symmetries),
    GameCheck("padding", _check_padding),
    GameCheck("gymnasium", _check_gymnasium),
)


def game_checks() -> Iterator[GameCheck]:
    """Every check, in the order :func:`check_game` runs them (a test suite can run each as a
    test of its own, as twolip's does over every registered game)."""
    yield from _CHECKS


def check_game(game: Game | str | type[Game], *, generated: int = 20, seed: int = 0) -> None:
    """Check ``game`` (a game object, a registered task's name, or a Game subclass) against the
    game contract; raises :class:`~twolip.errors.GameContractError` naming the first broken
    property, warns (:class:`GameContractWarning`) about advisory ones. ``generated`` instances
    drawn from ``seed`` are played beside the canonical ones."""
    from twolip.games.registry import get_game

    if isinstance(game, str):
        game = get_game(game)
    elif isinstance(game, type):
        cls = game
        try:
            game = cls()
        except Exception as exc:
            raise GameContractError(
                "construction", f"check_game({cls.__name__}): {cls.__name__}() failed: {exc}"
            ) from exc
    if not isinstance(game, Game):
        raise GameContractError(
            "construction",
            f"check_game: expected a twolip.games.Game, a task name or a Game subclass, got "
            f"{type(game).__name__}",
        )
    context = CheckContext(game, generated, seed)
    for check in _CHECKS:
        check(game, context)
