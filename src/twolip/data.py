"""Demonstrations and the contrastive state-action dataset (paper Section 3.1).

A demonstration is the expert's rollout on one training instance. Each demonstrated state gives
one positive (the expert's click) and negatives drawn from the other cells: every other cell by
default, or K sampled cells mixing nearby cells, cells holding the expert cell's token, and random
cells. A click whose next state equals the expert's next state is the same move as the expert's
(every wall click in Chase is the same "wait" as the expert's click on (0, 0)), so by default it
is dropped: it is neither a positive nor a negative. So is a click the expert makes later that was
a tie of its click (:func:`tied_later_clicks`): the expert's order among equally right clicks is
its own tie-break, not the rule.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, get_args

import numpy as np
import numpy.typing as npt

from twolip.bounds import check as check_bound
from twolip.errors import InvalidSettingsError
from twolip.games import Action, CodeGrid, Game, Symmetry, rollout_codes
from twolip.games.symmetry import element_symmetry
from twolip.settings_checks import check_choice, check_flag, check_integer
from twolip.splits import TRAIN_POOL

NegativeMode = Literal["all", "sampled"]
WeightMode = Literal["uniform", "state-balanced"]
EquivalentMode = Literal["drop", "positive", "negative"]
ReorderedMode = Literal["drop", "negative"]


@dataclass
class Demonstration:
    """The expert's rollout on one instance: ``actions[t]`` is taken in ``states[t]``."""

    instance_id: int
    states: list[CodeGrid]
    actions: list[Action]
    success: bool


def choose_demonstrations(num_demos: int, seed: int, pool: Sequence[int] = TRAIN_POOL) -> list[int]:
    """The training instances a run with ``num_demos`` demonstrations and ``seed`` uses (sorted)."""
    if not 1 <= num_demos <= len(pool):
        raise InvalidSettingsError(
            f"the number of demonstrations must be 1..{len(pool)}, got {num_demos}"
        )
    if num_demos == len(pool):
        return sorted(pool)
    rng = np.random.default_rng(seed)
    return sorted(int(i) for i in rng.choice(np.asarray(pool), size=num_demos, replace=False))


def collect_demonstrations(
    game: Game, instance_ids: Sequence[int], horizon: int | None = None
) -> list[Demonstration]:
    """Expert rollouts on the given canonical instances, each at most once (a demonstration
    given twice would count twice in the likelihood and sit on both sides of a held-out fold);
    ``horizon`` defaults to the game's."""
    horizon = game.horizon if horizon is None else horizon
    canonical = game.canonical_codes()
    ids = [check_integer("demonstration id", i, 0) for i in instance_ids]
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise InvalidSettingsError(
            f"{game.name}: demonstration {twice[0]} is listed twice in {ids}; expected distinct "
            "canonical instances"
        )
    demos = []
    for i in ids:
        if not 0 <= i < len(canonical):
            raise InvalidSettingsError(
                f"{game.name}: no canonical instance {i}; expected 0..{len(canonical) - 1}"
            )
        ro = rollout_codes(game, canonical[i], game.expert_codes, horizon=horizon)
        demos.append(
            Demonstration(
                instance_id=i, states=ro.states[:-1], actions=ro.actions, success=ro.success
            )
        )
    return demos


def moved_demonstration(game: Game, demo: Demonstration, symmetry: Symmetry) -> Demonstration:
    """``demo`` seen through one of the game's symmetries: every state moved (its tokens
    renamed as the symmetry says), every click moved to its image cell. Where the game declares
    the symmetry (:attr:`~twolip.games.Game.symmetries`) the copy is another demonstration of
    the same policy."""
    codes = symmetry.code_map(game.tokens)
    states = [symmetry.grid(s, codes) for s in demo.states]
    actions = [symmetry.cell(a, s.shape) for s, a in zip(demo.states, demo.actions, strict=True)]
    return Demonstration(demo.instance_id, states, actions, demo.success)


def mirrored_demonstration(game: Game, demo: Demonstration) -> Demonstration:
    """``demo`` in the game's declared left-right mirror (:func:`moved_demonstration`), e.g.
    ReachForTheStar's with its two arrows swapped."""
    mirror = game.symmetry("flip_lr")
    if mirror is None:
        raise InvalidSettingsError(
            f"{game.name}: mirror images need a left-right mirror among the game's symmetries "
            "(Game.symmetries), and it declares none"
        )
    return moved_demonstration(game, demo, mirror)


@dataclass
class ContrastiveDataset:
    """Labelled (state, action) examples: row ``i`` is cell ``cells[i]`` of ``states[state_of[i]]``."""

    states: list[CodeGrid]
    state_demo: npt.NDArray[np.int64]
    """Index of the demonstration each state comes from."""
    state_of: npt.NDArray[np.int64]
    cells: npt.NDArray[np.int64]
    """(n, 2) clicked cells."""
    y: npt.NDArray[np.bool_]
    w: npt.NDArray[np.float64]
    equivalent_dropped: int = 0
    reordered_dropped: int = 0
    """Negatives left out as ties the expert took later (``reordered="drop"``)."""
    settings: dict[str, object] = field(default_factory=dict)
    demo_origin: npt.NDArray[np.int64] | None = None
    """For each demonstration (a ``state_demo`` index), the demonstration it was made from: a
    mirror image names its original. None: each demonstration is its own."""

    def __len__(self) -> int:
        return len(self.y)

    @property
    def state_origin(self) -> npt.NDArray[np.int64]:
        """The original demonstration of each state, which held-out folds group by, so that a
        demonstration and its mirror image are never on both sides of a fold."""
        if self.demo_origin is None:
            return self.state_demo
        return self.demo_origin[self.state_demo]

    @property
    def num_positive(self) -> int:
        return int(self.y.sum())

    def rows_of_state(self, s: int) -> npt.NDArray[np.int64]:
        return np.flatnonzero(self.state_of == s)


def _sample_negatives(
    codes: CodeGrid, expert: Action, k: int, rng: np.random.Generator
) -> npt.NDArray[np.int64]:
    """K cells other than the expert's: ~55% within Manhattan distance 2, ~30% with the expert
    cell's token, the rest uniform; without replacement, topped up from the remaining cells."""
    h, w = codes.shape
    rr, cc = np.divmod(np.arange(h * w), w)
    er, ec = expert
    others = (rr != er) | (cc != ec)
    local = others & (np.abs(rr - er) + np.abs(cc - ec) <= 2)
    same = others & (codes.ravel() == codes[er, ec])
    quotas = np.floor(np.array([0.55, 0.30, 0.15]) * k).astype(int)
    remainder = k - quotas.sum()
    fractions = np.array([0.55, 0.30, 0.15]) * k - quotas
    quotas[np.argsort(-fractions, kind="stable")[:remainder]] += 1
    chosen = np.zeros(h * w, dtype=bool)
    for pool, quota in zip((local, same, others), quotas, strict=True):
        candidates = np.flatnonzero(pool & ~chosen)
        take = rng.choice(candidates, size=min(quota, len(candidates)), replace=False)
        chosen[take] = True
    missing = k - int(chosen.sum())
    if missing > 0:
        candidates = np.flatnonzero(others & ~chosen)
        chosen[rng.choice(candidates, size=min(missing, len(candidates)), replace=False)] = True
    return np.flatnonzero(chosen)


def check_dataset_options(
    negatives: Any, num_negatives: Any, weights: Any, equivalent: Any, reordered: Any
) -> None:
    """The dataset's options, as :func:`build_dataset` and :class:`DatasetSettings` take them."""
    check_choice("negatives", negatives, get_args(NegativeMode))
    check_choice("weights", weights, get_args(WeightMode))
    check_choice("equivalent", equivalent, get_args(EquivalentMode))
    check_choice("reordered", reordered, get_args(ReorderedMode))
    if negatives == "sampled":
        check_bound("num_negatives", num_negatives)


@dataclass(frozen=True)
class DatasetSettings:
    """How demonstrations become the contrastive dataset (see :func:`build_dataset`)."""

    negatives: NegativeMode = "all"
    num_negatives: int = 40
    weights: WeightMode = "uniform"
    equivalent: EquivalentMode = "drop"
    reordered: ReorderedMode = "drop"
    """``"drop"``: the expert's later clicks that are ties of its click (:func:`tied_later_clicks`)
    are not negatives; ``"negative"``: every cell but the expert's and its equivalents is one.
    Chosen across tasks by ``studies/reordered_clicks.py`` (``studies/results/reordered.md``)."""
    mirror: bool = False
    """Also learn from every demonstration's mirror image (:func:`mirrored_demonstration`),
    numbered after the demonstrations themselves."""
    symmetries: bool = False
    """Also learn from every demonstration under each symmetry the game declares (every element
    of :attr:`~twolip.games.Game.symmetry_group` but the identity; :func:`moved_demonstration`),
    numbered after the demonstrations themselves; it includes the mirror where one is declared,
    so ``mirror`` then adds nothing."""

    def check(self) -> None:
        """Raise :class:`~twolip.errors.InvalidSettingsError` for a field it cannot build with."""
        check_dataset_options(
            self.negatives, self.num_negatives, self.weights, self.equivalent, self.reordered
        )
        check_flag("mirror", self.mirror)
        check_flag("symmetries", self.symmetries)

    def to_json(self) -> dict[str, Any]:
        """The fields; ``mirror`` only when on, so settings recorded before it existed (and
        their digests) read the same."""
        data = asdict(self)
        for flag in ("mirror", "symmetries"):
            if not data[flag]:
                del data[flag]
        return data

    def build(self, game: Game, demos: Sequence[Demonstration], seed: int) -> ContrastiveDataset:
        """The dataset of ``demos`` (and their images under the game's symmetries with
        ``symmetries``, or their mirror images with ``mirror``); ``seed`` drives the sampled
        negatives."""
        originals = len(demos)
        if self.symmetries:
            moves = [s for s in map(element_symmetry, game.symmetry_group) if s is not None]
            demos = [*demos, *(moved_demonstration(game, d, s) for s in moves for d in demos)]
        elif self.mirror:
            if not game.mirror_symmetric:
                raise InvalidSettingsError(
                    f"{game.name}: mirror images need a left-right mirror among the game's "
                    "symmetries (Game.symmetries), and it declares none; learn without "
                    "mirror=True"
                )
            demos = [*demos, *(mirrored_demonstration(game, d) for d in demos)]
        data = build_dataset(
            game,
            demos,
            negatives=self.negatives,
            num_negatives=self.num_negatives,
            weights=self.weights,
            equivalent=self.equivalent,
            reordered=self.reordered,
            rng=np.random.default_rng(seed),
        )
        if len(demos) > originals:
            data.demo_origin = np.arange(len(demos), dtype=np.int64) % originals
        return data


def build_dataset(
    game: Game,
    demos: Sequence[Demonstration],
    *,
    negatives: NegativeMode = "all",
    num_negatives: int = 40,
    weights: WeightMode = "uniform",
    equivalent: EquivalentMode = "drop",
    reordered: ReorderedMode = "drop",
    rng: np.random.Generator | None = None,
) -> ContrastiveDataset:
    """The contrastive dataset D_sa of the demonstrations.

    ``equivalent`` says how a click with the same next state as the expert's is labelled:
    ``"drop"`` (default) leaves it out, ``"positive"`` counts it as another expert action,
    ``"negative"`` keeps it as a negative as a naive reading of the protocol would.
    ``reordered="drop"`` leaves out of a step's negatives the expert's later clicks that were ties
    of its click there (:func:`tied_later_clicks`); ``"negative"`` keeps them.
    ``rng`` is needed only for sampled negatives.
    """
    check_dataset_options(negatives, num_negatives, weights, equivalent, reordered)
    if negatives == "sampled" and rng is None:
        raise InvalidSettingsError("sampled negatives need a seeded numpy Generator (rng=...)")
    states: list[CodeGrid] = []
    state_demo: list[int] = []
    state_of: list[npt.NDArray[np.int64]] = []
    cells: list[npt.NDArray[np.int64]] = []
    labels: list[npt.NDArray[np.bool_]] = []
    example_w: list[npt.NDArray[np.float64]] = []
    dropped = reordered_dropped = 0
    for d, demo in enumerate(demos):
        ties = tied_later_clicks(game, demo) if reordered == "drop" else [set()] * len(demo.states)
        for codes, expert, tied in zip(demo.states, demo.actions, ties, strict=True):
            h, w = codes.shape
            expert_flat = expert[0] * w + expert[1]
            if negatives == "all":
                cand = np.delete(np.arange(h * w), expert_flat)
            else:
                assert rng is not None  # checked above, for the type checker
                cand = _sample_negatives(codes, expert, num_negatives, rng)
            same = _same_outcome(game, codes, expert, cand) if equivalent != "negative" else None
            extra_pos = np.empty(0, dtype=np.int64)
            if same is not None:
                dropped += int(same.sum())
                if equivalent == "positive":
                    extra_pos = cand[same]
                cand = cand[~same]
            if tied:
                keep = ~np.isin(cand, sorted(tied))
                reordered_dropped += int((~keep).sum())
                cand = cand[keep]
            pos = np.concatenate([[expert_flat], extra_pos]).astype(np.int64)
            flat = np.concatenate([pos, cand])
            y = np.zeros(len(flat), dtype=bool)
            y[: len(pos)] = True
            if weights == "state-balanced":
                wt = np.where(y, 1.0 / len(pos), 1.0 / max(len(cand), 1))
            else:
                wt = np.ones(len(flat))
            s = len(states)
            states.append(codes)
            state_demo.append(d)
            state_of.append(np.full(len(flat), s, dtype=np.int64))
            cells.append(np.stack(np.divmod(flat, w), axis=1))
            labels.append(y)
            example_w.append(wt)
    if not states:
        raise InvalidSettingsError("no demonstrated states: the demonstrations are empty")
    return ContrastiveDataset(
        states=states,
        state_demo=np.asarray(state_demo, dtype=np.int64),
        state_of=np.concatenate(state_of),
        cells=np.concatenate(cells).astype(np.int64),
        y=np.concatenate(labels),
        w=np.concatenate(example_w),
        equivalent_dropped=dropped,
        reordered_dropped=reordered_dropped,
        settings={
            "negatives": negatives,
            "num_negatives": num_negatives if negatives == "sampled" else None,
            "weights": weights,
            "equivalent": equivalent,
            "reordered": reordered,
        },
    )


def _same_outcome(
    game: Game, codes: CodeGrid, expert: Action, candidates: npt.NDArray[np.int64]
) -> npt.NDArray[np.bool_]:
    """Which candidate clicks lead to exactly the expert's next state, reward and done."""
    w = codes.shape[1]
    target, t_reward, t_done = game.step_codes(codes, expert)
    out = np.zeros(len(candidates), dtype=bool)
    for i, flat in enumerate(candidates):
        nxt, reward, done = game.step_codes(codes, (int(flat // w), int(flat % w)))
        out[i] = reward == t_reward and done == t_done and np.array_equal(nxt, target)
    return out


def tied_later_clicks(game: Game, demo: Demonstration) -> list[set[int]]:
    """For each step of ``demo``, the flat cells of the expert's later clicks that were ties of its
    click there: on the same token, with nothing in their 3x3 surroundings changed by the clicks
    in between, and such that made first, with the expert's clicks in between after it, they
    reach the very state the expert reached, with the same rewards and the episode going on as
    long. The expert's order among such clicks (the leftmost of several lowest towers first) is
    its own tie-break, not the rule; the surroundings condition keeps a click that the clicks
    before it made right (a block stacked on the one drawn below it) a negative."""
    return later_clicks_that(
        game,
        demo,
        lambda states, t, x: (
            states[t][x] == states[t][tuple(demo.actions[t])] and _untouched(states[t:], x)
        ),
    )


def later_clicks_that(
    game: Game,
    demo: Demonstration,
    also: Callable[[Sequence[CodeGrid], int, tuple[int, int]], bool],
) -> list[set[int]]:
    """For each step ``t`` of ``demo``, the flat cells ``x`` of the expert's later clicks (each
    at its first click after ``t``, at step ``k``) for which ``also(states[: k + 1], t, x)`` holds
    and that made first at ``t``, with the expert's clicks in between after it, reach the state
    the expert reached after step ``k`` with the same rewards, the episode going on as long."""
    states, actions = demo.states, demo.actions
    outcomes = [game.step_codes(codes, a) for codes, a in zip(states, actions, strict=True)]
    out: list[set[int]] = [set() for _ in states]
    for t, codes in enumerate(states):
        seen = {(int(actions[t][0]), int(actions[t][1]))}
        for k in range(t + 1, len(states)):
            x = (int(actions[k][0]), int(actions[k][1]))
            if x in seen:
                continue
            seen.add(x)
            if also(states[: k + 1], t, x) and _reorders(
                game, codes, x, actions[t:k], outcomes[t : k + 1]
            ):
                out[t].add(x[0] * codes.shape[1] + x[1])
    return out


def _untouched(states: Sequence[CodeGrid], cell: tuple[int, int]) -> bool:
    """Whether the 3x3 window around ``cell`` is the same in every one of ``states``."""
    r, c = cell
    window = (slice(max(r - 1, 0), r + 2), slice(max(c - 1, 0), c + 2))
    return all(np.array_equal(s[window], states[0][window]) for s in states[1:])


def _reorders(
    game: Game,
    codes: CodeGrid,
    first: Action,
    between: Sequence[Action],
    outcomes: Sequence[tuple[CodeGrid, float, bool]],
) -> bool:
    """Whether ``first`` and then ``between`` from ``codes`` ends where the expert's ``between``
    and then ``first`` did (``outcomes``: the expert's steps), with the same total reward and
    the episode going on until the last step, as the expert's did."""
    grid, total, done = codes, 0.0, False
    for action in (first, *between):
        if done:
            return False
        grid, reward, done = game.step_codes(grid, action)
        total += reward
    target, _, target_done = outcomes[-1]
    return (
        done == target_done
        and total == sum(r for _, r, _ in outcomes)
        and np.array_equal(grid, target)
    )
