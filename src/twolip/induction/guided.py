"""The offline guided proposer: collision-guided repair with a grammar search instead of an LLM.

It starts from the smallest library that says anything about a click: which token is at the
clicked cell, and which tokens are present in the state (a state-level gate such as "a piece
is selected", which the two-click games need to tell a selection step from a move). Each round
it searches a larger pool of programs (best first by prior, evaluated vectorized over whole
grids) for those that split the top collision buckets:

* **Splitting.** A candidate's gain is the number of errors it removes from R*'s numerator on
  those buckets; when no single program removes one (a conjunction is needed), the gain is the
  Gini impurity it removes instead. Among the candidates whose gain is at least ``near_best``
  times the best gain, the one with the highest prior wins, so a simple program beats a
  slightly better complex one. ``per_round`` features are picked greedily, each on the buckets
  as split by the ones before it.
* **Screening** (``screen_particles > 0``). The ``shortlist`` best splitters are offered, with
  the library, to the learner's own posterior, and the programs its ``screen_particles`` best
  rules use are proposed too (up to ``per_round``): the programs a compact rule wants, which
  the greedy gain cannot see.

Programs that test whether a cell two or more steps away is off the grid are not proposed
(``allow_anchors`` lifts this, for comparisons): they locate the click by its distance to the
board's edge, a coordinate anchor that fits the demonstrations' board sizes and nothing else
(the DSL form of Appendix G's shortcuts). The loop keeps a round only if R* fell.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from twolip.bitpack import PackedColumns, transpose_packed
from twolip.data import ContrastiveDataset
from twolip.errors import InvalidSettingsError
from twolip.features.collisions import bucket_ids
from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import check_families, family_programs
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.syntax import (
    AtActionCell,
    AtCellWithValue,
    CellIsValue,
    CountAround,
    GroupElement,
    LocalProgram,
    Program,
    Scanning,
    Shifted,
    clicked_cell_test,
    disjunctive_form,
)
from twolip.features.library import Feature, dsl_feature
from twolip.games import Game
from twolip.induction.loop import RepairRequest
from twolip.learner import PolicyLearner
from twolip.policy.rows import group_sums


def is_token_program(program: Program) -> bool:
    """``at_action_cell(cell_is_value(t))`` (what is clicked) or
    ``at_cell_with_value(t, cell_is_value(t))`` (t is present in the state)."""
    tree = program.tree
    if not isinstance(tree, AtActionCell | AtCellWithValue):
        return False
    if isinstance(tree, AtActionCell):
        return clicked_cell_test(tree) is not None
    inner = tree.local_program
    return isinstance(inner, CellIsValue) and inner.value == tree.value


def _anchored(node: LocalProgram, nearest: int) -> bool:
    if isinstance(node, Shifted):
        far = max(abs(node.direction[0]), abs(node.direction[1])) >= nearest
        cond = node.condition
        if far and isinstance(cond, CellIsValue) and cond.value is None:
            return True
        return _anchored(cond, nearest)
    if isinstance(node, Scanning):
        return _anchored(node.true_condition, nearest) or _anchored(node.false_condition, nearest)
    return nearest == 1 and isinstance(node, CountAround) and node.value is None


def is_position_anchor(program: Program, border_matters: bool = True) -> bool:
    """True if the program tests a cell two or more steps away for being off the grid, or
    (where the game does not declare that its border matters) any cell off the grid, or
    counts off-grid neighbours: tests that locate a click by its distance to the edge."""
    nearest = 2 if border_matters else 1
    return any(
        _anchored(t.local_program, nearest) for c in disjunctive_form(program.tree) for t, _ in c
    )


@dataclass(frozen=True)
class _PoolPrograms:
    programs: tuple[Program, ...]
    family_of: tuple[str | None, ...]
    anchored: npt.NDArray[np.bool_]
    index: Mapping[str, int]
    evaluator: ProgramEvaluator


@lru_cache(maxsize=4)
def _pool_programs(
    size: int,
    families: tuple[str, ...],
    tokens: tuple[str, ...],
    group: tuple[GroupElement, ...],
    border_matters: bool,
) -> _PoolPrograms:
    """A pool's programs for one vocabulary, compiled: the same for every run of a process
    on that game (a sweep learns hundreds), so made once; shared read-only."""
    programs = enumerate_programs(tokens, size)
    family_of: list[str | None] = [None] * len(programs)
    known = {p.text for p in programs}
    for name in families:
        extra = [p for p in family_programs([name], tokens, group) if p.text not in known]
        known |= {p.text for p in extra}
        programs += extra
        family_of += [name] * len(extra)
    anchored = np.array([is_position_anchor(p, border_matters) for p in programs], dtype=bool)
    anchored.setflags(write=False)
    index = MappingProxyType({p.text: i for i, p in enumerate(programs)})
    evaluator = ProgramEvaluator(programs, tokens)
    return _PoolPrograms(tuple(programs), tuple(family_of), anchored, index, evaluator)


class ProgramPool:
    """The grammar's first ``size`` programs, then those of the named program ``families``
    (:mod:`twolip.features.dsl.families`) not among them, and their values on one dataset's
    examples.

    The values are computed once (vectorized over whole grids, state by state) and kept
    bit-packed, one row per example; every proposer of a run can share them, since they depend
    only on the programs and the dataset.
    """

    def __init__(self, size: int, families: Sequence[str] = ()) -> None:
        if size < 1:
            raise InvalidSettingsError(
                f"the program pool needs at least one program, got size {size}"
            )
        self.size = size
        self.families = check_families(families)  # an unknown name fails here, not mid-run
        self.programs: list[Program] = []
        self.family_of: list[str | None] = []
        """The family each program came from (None: the grammar's prefix)."""
        self.anchored = np.zeros(0, dtype=bool)
        """Which programs are coordinate anchors (:func:`is_position_anchor`)."""
        self.index: Mapping[str, int] = {}
        """Position of each program's text."""
        self._vocabulary: tuple[tuple[str, ...], tuple[GroupElement, ...], bool] | None = None
        """What the programs were enumerated for: the game's tokens, symmetries and border."""
        self._evaluator: ProgramEvaluator | None = None
        self._data: ContrastiveDataset | None = None
        self._packed: npt.NDArray[np.uint8] | None = None
        self._by_program: npt.NDArray[np.uint8] | None = None

    def prepare(self, game: Game, data: ContrastiveDataset) -> None:
        """Enumerate for ``game`` (once) and bind to ``data`` (dropping values of other data)."""
        vocabulary = (tuple(game.tokens), game.symmetry_group, game.border_matters)
        if self._vocabulary != vocabulary:
            made = _pool_programs(self.size, self.families, *vocabulary)
            self.programs, self.family_of = list(made.programs), list(made.family_of)
            self.anchored, self.index = made.anchored, made.index
            self._evaluator = made.evaluator
            self._vocabulary = vocabulary
            self._data = None
        if self._data is not data:
            self._data = data  # held, so the values can never belong to another dataset
            self._packed = None
            self._by_program = None

    def _all_packed(self) -> npt.NDArray[np.uint8]:
        """(examples x ceil(programs / 8)): every program on every example, bit-packed."""
        if self._packed is None:
            data, evaluator = self._data, self._evaluator
            if data is None or evaluator is None:
                raise RuntimeError("ProgramPool used before prepare(game, data)")
            packed = np.zeros((len(data), (len(self.programs) + 7) // 8), dtype=np.uint8)
            for s, codes in enumerate(data.states):
                rows = data.rows_of_state(s)
                flat = data.cells[rows, 0] * codes.shape[1] + data.cells[rows, 1]
                masks = evaluator.masks(codes).reshape(len(self.programs), -1)
                packed[rows] = np.packbits(masks[:, flat].T, axis=1)
            self._packed = packed
        return self._packed

    def packed_columns(self, programs: npt.NDArray[np.int64]) -> PackedColumns:
        """Values of ``programs`` on every row of the bound dataset, packed by program."""
        packed = self._all_packed()
        if self._by_program is None:
            self._by_program = transpose_packed(packed, len(self.programs))
        return PackedColumns(self._by_program[programs], packed.shape[0])

    def packed_rows(self, rows: npt.NDArray[np.int64]) -> npt.NDArray[np.uint8]:
        """All programs' values on the given rows, bit-packed along the programs."""
        return self._all_packed()[rows]

    def offered(self, families: Sequence[str]) -> npt.NDArray[np.bool_]:
        """Which programs a proposer drawing on ``families`` may use: the grammar's prefix and
        the programs of those families."""
        wanted = set(families)
        return np.array([f is None or f in wanted for f in self.family_of], dtype=bool)

    def columns(
        self, rows: npt.NDArray[np.int64], programs: npt.NDArray[np.int64] | None = None
    ) -> npt.NDArray[np.bool_]:
        """Values of ``programs`` (default: all) on the bound dataset's rows: (rows x programs)."""
        packed = self._all_packed()
        if programs is None:
            return np.unpackbits(packed[rows], axis=1, count=len(self.programs)).view(np.bool_)
        if len(programs) >= packed.shape[1]:  # many programs: unpack the rows, then pick
            every = np.unpackbits(packed[rows], axis=1, count=len(self.programs))
            return every.view(np.bool_)[:, programs]
        picked = packed[:, programs // 8][rows]  # few columns first, then rows
        return ((picked >> (7 - programs % 8).astype(np.uint8)) & 1).view(np.bool_)


@dataclass
class GuidedProposer:
    """Grammar search for bucket-splitting programs (no network, no API key)."""

    initial_programs: int | None = None
    """None: the token library (see the module doc); N: the grammar's first N programs."""
    pool_size: int = 5000
    per_round: int = 4
    near_best: float = 0.5
    screen_particles: int = 0
    shortlist: int = 50
    allow_anchors: bool = False
    """Propose coordinate anchors too (:func:`is_position_anchor`); only for comparisons."""
    families: tuple[str, ...] = ()
    """Program families (:data:`twolip.features.dsl.families.FAMILIES`) the start library
    holds whole and repair may draw from too; their programs in a shared pool are otherwise
    left alone."""
    learner: PolicyLearner = field(default_factory=PolicyLearner)
    """Whose posterior screens candidates (the run's learner, for the same priors)."""
    pool: ProgramPool | None = None
    """Shared with other proposers of the run to evaluate the programs once; None: its own."""
    name: str = "guided"
    _used: set[str] = field(default_factory=set, init=False, repr=False)
    _data: ContrastiveDataset | None = field(default=None, init=False, repr=False)
    _next_id: int = field(default=1, init=False, repr=False)
    """The number of the next feature id: ids are issued once per run, so a repair feature
    never takes the id of an initial one the filter refused."""

    def __post_init__(self) -> None:
        if self.per_round < 1:
            raise InvalidSettingsError(f"per_round must be >= 1, got {self.per_round}")
        if self.screen_particles < 0 or self.shortlist < 1:
            raise InvalidSettingsError(
                f"screen_particles must be >= 0 and shortlist >= 1, got "
                f"{self.screen_particles} and {self.shortlist}"
            )

    @property
    def _pool(self) -> list[Program]:
        assert self.pool is not None
        return self.pool.programs

    def _prepare(self, game: Game, data: ContrastiveDataset) -> None:
        n = max(self.pool_size, self.initial_programs or 0)
        pool = self.pool
        if pool is None or pool.size < n or not set(self.families) <= set(pool.families):
            pool = self.pool = ProgramPool(n, self.families)
        pool.prepare(game, data)
        if self._data is not data:
            self._data = data
            self._used = set()
            self._next_id = 1

    def initial(self, game: Game, data: ContrastiveDataset) -> list[Feature]:
        self._prepare(game, data)
        assert self.pool is not None
        offered = self._offered_at_start()
        if self.initial_programs is None:
            start = [p for p in self._pool if is_token_program(p)]
        else:
            first = self._pool[: self.initial_programs]
            start = [p for p, ok in zip(first, offered[: len(first)], strict=True) if ok]
        families = set(self.families)
        whole = [
            (p, f)
            for p, f, ok in zip(self._pool, self.pool.family_of, offered, strict=True)
            if f in families and ok
        ]
        feats = [
            dsl_feature(p.text, p.log_prior, i, origin=origin or "initial")
            for i, (p, origin) in enumerate([(p, None) for p in start] + whole, 1)
        ]
        self._used = {f.source for f in feats}
        self._next_id = len(feats) + 1
        return feats

    def _offered_at_start(self) -> npt.NDArray[np.bool_]:
        """Which pool programs the start library may hold: all of them, the few coordinate
        anchors among the grammar's first programs and the families too, which repair never
        proposes. Leaving them out of the start as well was measured and lost on the tasks
        left out (``studies/results/start_anchors.md``)."""
        return np.ones(len(self._pool), dtype=bool)

    def _columns(
        self, rows: npt.NDArray[np.int64], programs: npt.NDArray[np.int64] | None = None
    ) -> npt.NDArray[np.bool_]:
        assert self.pool is not None
        return self.pool.columns(rows, programs)

    def values_of(self, features: list[Feature], data: ContrastiveDataset) -> PackedColumns | None:
        """The values of our own programs on ``data`` (examples x features, packed by feature),
        read from the pool instead of evaluated again; None for anything else (the loop then
        evaluates)."""
        if self.pool is None or self._data is not data:
            return None
        index = self.pool.index
        rows = [index.get(f.source, -1) if f.kind == "dsl" else -1 for f in features]
        if not features or min(rows) < 0:
            return None
        return self.pool.packed_columns(np.asarray(rows, dtype=np.int64))

    def _usable(self) -> npt.NDArray[np.bool_]:
        assert self.pool is not None
        fresh = np.array([p.text not in self._used for p in self._pool], dtype=bool)
        fresh &= self.pool.offered(self.families)
        return fresh if self.allow_anchors else fresh & ~self.pool.anchored

    def repair(self, request: RepairRequest) -> list[Feature]:
        data = request.data
        self._prepare(request.game, data)
        self._used |= {f.source for f in request.library}
        buckets = request.collisions.mixed[: request.top_buckets]
        if not buckets:
            return []
        rows = np.concatenate([b.rows for b in buckets]).astype(np.int64)
        bucket_of = np.concatenate([np.full(len(b.rows), i) for i, b in enumerate(buckets)])
        assert self.pool is not None
        packed = self.pool.packed_rows(rows)
        first, counts = _merge_rows(packed, data.y[rows], bucket_of)
        merged = packed[first]
        y, bucket_of = data.y[rows][first], bucket_of[first]
        # Only programs that vary on these rows can split them (a constant one gains nothing).
        varies = np.bitwise_or.reduce(merged, axis=0) & ~np.bitwise_and.reduce(merged, axis=0)
        usable = self._usable()
        cols = np.flatnonzero(np.unpackbits(varies, count=len(self._pool)).view(np.bool_) & usable)
        if len(cols) == 0:
            return []
        bits = np.take(np.unpackbits(merged, axis=1, count=len(self._pool)), cols, axis=1)
        C, Cf = bits.view(np.bool_), bits.astype(np.float32)
        gains = _split_gain(Cf, y, bucket_of, counts)
        full = _spread(gains, cols, len(self._pool))
        shortlist = _rank_splitters(*full, usable)
        picks = [int(cols[j]) for j in self._split(C, Cf, y, bucket_of, counts, cols, gains)]
        self._used |= {self._pool[i].text for i in picks}
        if self.screen_particles:
            screened = self._screen(request, [i for i in shortlist if i not in picks])
            picks += screened
            self._used |= {self._pool[i].text for i in screened}
        start_id = max(self._next_id, len(request.library) + 1)
        self._next_id = start_id + len(picks)
        return [
            dsl_feature(
                self._pool[i].text,
                self._pool[i].log_prior,
                start_id + k,
                origin=f"guided-{request.round}",
            )
            for k, i in enumerate(picks)
        ]

    def _split(
        self,
        C: npt.NDArray[np.bool_],
        Cf: npt.NDArray[np.float32],
        y: npt.NDArray[np.bool_],
        bucket_of: npt.NDArray[np.int64],
        counts: npt.NDArray[np.int64],
        cols: npt.NDArray[np.int64],
        gains: tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]],
    ) -> list[int]:
        """Greedy splitting over the candidate columns ``C`` (pool programs ``cols``):
        ``per_round`` picks (column positions), each on the buckets split by those before
        (``gains``: the split gains on the buckets as given)."""
        priors = np.array([self._pool[i].log_prior for i in cols])
        usable = np.ones(len(cols), dtype=bool)
        picks: list[int] = []
        for k in range(self.per_round):
            errors, gini = gains if k == 0 else _split_gain(Cf, y, bucket_of, counts)
            errors = np.where(usable, errors, 0)
            gini = np.where(usable, gini, 0.0)
            gain = errors.astype(np.float64) if errors.max() > 0 else gini
            top = gain.max()
            if top <= 1e-12:
                break
            near_best = usable & (gain >= self.near_best * top)
            best = int(np.argmax(np.where(near_best, priors, -np.inf)))
            picks.append(best)
            usable[best] = False
            bucket_of = bucket_of * 2 + C[:, best]
        return picks

    def _screen(self, request: RepairRequest, ranked: list[int]) -> list[int]:
        """Pool programs (from ``ranked``, best splitters first) that the posterior's best
        ``screen_particles`` rules over library + shortlist use, at most ``per_round``."""
        data = request.data
        candidates = np.asarray(ranked[: 3 * self.shortlist], dtype=np.int64)
        if len(candidates) == 0:
            return []
        Xc = self._columns(np.arange(len(data), dtype=np.int64), candidates)
        varies = Xc.any(axis=0) & ~Xc.all(axis=0)
        by_prior = np.argsort([-self._pool[i].log_prior for i in candidates], kind="stable")
        _, first = bucket_ids(Xc.T[by_prior])  # identical columns: keep the simplest copy
        distinct = np.zeros(len(candidates), dtype=bool)
        distinct[by_prior[first]] = True
        keep = np.flatnonzero(varies & distinct)[: self.shortlist]
        if len(keep) == 0:
            return []
        lib_priors = np.array([f.log_prior for f in request.library], dtype=np.float64)
        priors = np.concatenate([lib_priors, [self._pool[i].log_prior for i in candidates[keep]]])
        X = np.concatenate([request.X, Xc[:, keep]], axis=1)
        posterior, _ = self.learner.single_seed().infer(
            X, data.y, data.w, priors, groups=data.state_of
        )
        n_lib = request.X.shape[1]
        picks: list[int] = []
        for rule in posterior.particles[: self.screen_particles]:
            for j in rule.features:
                if j < n_lib:
                    continue  # a library feature, already in
                pick = int(candidates[keep[j - n_lib]])
                if pick not in picks and len(picks) < self.per_round:
                    picks.append(pick)
        return picks


def _spread(
    gains: tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]],
    cols: npt.NDArray[np.int64],
    size: int,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Gains of columns ``cols`` placed in arrays over the whole pool (0 elsewhere)."""
    errors, gini = np.zeros(size, dtype=np.int64), np.zeros(size)
    errors[cols], gini[cols] = gains
    return errors, gini


def _rank_splitters(
    errors: npt.NDArray[np.int64], gini: npt.NDArray[np.float64], usable: npt.NDArray[np.bool_]
) -> list[int]:
    """Usable programs with a positive gain, most errors removed first, then most impurity."""
    ok = usable & ((errors > 0) | (gini > 1e-12))
    idx = np.flatnonzero(ok)
    order = np.lexsort((-gini[idx], -errors[idx]))
    return [int(i) for i in idx[order]]


def _impurity(p: npt.NDArray[np.int64], n: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """Gini impurity of a bucket in example units: 2 p n / (p + n); 0 for an empty bucket."""
    tot = p + n
    out: npt.NDArray[np.float64] = np.divide(2.0 * p * n, tot, out=np.zeros(p.shape), where=tot > 0)
    return out


def _merge_rows(
    packed: npt.NDArray[np.uint8], y: npt.NDArray[np.bool_], bucket_of: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Rows equal in every pool column (``packed``: bit-packed rows), label and bucket, merged:
    the first row of each group and the group sizes. Most negatives are alike, and every later
    split depends on those columns only, so merged rows stay together."""
    bits = max(1, int(bucket_of.max()).bit_length())
    tag = np.stack([y, *(((bucket_of >> k) & 1).astype(bool) for k in range(bits))], axis=1)
    keys = np.ascontiguousarray(np.concatenate([packed, np.packbits(tag, axis=1)], axis=1))
    _, first, ids = np.unique(
        keys.view(np.dtype((np.void, keys.shape[1]))).ravel(),
        return_index=True,
        return_inverse=True,
    )
    counts = np.bincount(ids.ravel(), minlength=len(first)).astype(np.int64)
    return first.astype(np.int64), counts


def _split_gain(
    Cf: npt.NDArray[np.float32],
    y: npt.NDArray[np.bool_],
    bucket_of: npt.NDArray[np.int64],
    counts: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """For each candidate column: errors of R*'s numerator removed, and Gini impurity removed.

    Rows are weighted by ``counts``; group sums are one pass over the rows whatever the number
    of groups (exact in float32 for the counts of any dataset twolip builds, well below 2**24).
    """
    _, b = np.unique(bucket_of, return_inverse=True)
    nb = int(b.max()) + 1
    group = b * 2 + y
    ones = np.rint(group_sums(Cf, group, 2 * nb, counts)).astype(np.int64)
    sizes = np.bincount(group, weights=counts, minlength=2 * nb).astype(np.int64)
    n1, p1 = ones[0::2], ones[1::2]
    n_tot, p_tot = sizes[0::2], sizes[1::2]
    p0, n0 = p_tot[:, None] - p1, n_tot[:, None] - n1
    errors = np.minimum(p_tot, n_tot).sum() - (np.minimum(p1, n1) + np.minimum(p0, n0)).sum(axis=0)
    gini = _impurity(p_tot, n_tot).sum() - (_impurity(p1, n1) + _impurity(p0, n0)).sum(axis=0)
    return errors, gini
