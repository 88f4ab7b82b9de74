"""The offline guided proposer: collision-guided repair with a grammar search instead of an LLM.

It starts from the grammar's first few programs and, each round, searches a larger pool of
programs (best first by prior, evaluated vectorized over whole grids) for those that split the
top collision buckets. A candidate's gain is the number of errors it removes from R*'s
numerator on those buckets; when no single program removes one (a conjunction is needed), the
gain is the Gini impurity it removes instead, which rewards any separation of positives from
negatives. Among the candidates whose gain is at least ``near_best`` times the best gain, the
one with the highest prior wins, so a simple program beats a slightly better complex one.
Several features are picked greedily per round, each on the buckets as split by the ones
before it; the loop then keeps the round only if R* fell.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset
from twolip.features.collisions import bucket_ids
from twolip.features.dsl import Program, ProgramEvaluator, enumerate_programs
from twolip.features.engine import remember_programs
from twolip.features.library import Feature, dsl_feature
from twolip.games import Game
from twolip.induction.loop import RepairRequest


@dataclass
class GuidedProposer:
    """Grammar search for bucket-splitting programs (no network, no API key)."""

    initial_programs: int = 20
    pool_size: int = 5000
    per_round: int = 4
    near_best: float = 0.5
    name: str = "guided"
    _pool: list[Program] = field(default_factory=list, init=False, repr=False)
    _evaluator: ProgramEvaluator | None = field(default=None, init=False, repr=False)
    _state_masks: dict[int, npt.NDArray[np.uint8]] = field(
        default_factory=dict, init=False, repr=False
    )
    _used: set[str] = field(default_factory=set, init=False, repr=False)
    _data: ContrastiveDataset | None = field(default=None, init=False, repr=False)

    def _prepare(self, game: Game, data: ContrastiveDataset) -> None:
        if self._evaluator is not None and self._data is data:
            return
        n = max(self.pool_size, self.initial_programs)
        self._pool = enumerate_programs(game.tokens, n)
        remember_programs(self._pool)
        self._evaluator = ProgramEvaluator(self._pool, game.tokens)
        self._state_masks = {}
        self._data = data  # held, so the cached masks can never belong to another dataset

    def initial(self, game: Game, data: ContrastiveDataset) -> list[Feature]:
        self._prepare(game, data)
        feats = [
            dsl_feature(p.text, p.log_prior, i, origin="initial")
            for i, p in enumerate(self._pool[: self.initial_programs], 1)
        ]
        self._used = {f.source for f in feats}
        return feats

    def _masks(self, data: ContrastiveDataset, s: int) -> npt.NDArray[np.uint8]:
        """Pool values on every cell of state ``s``, bit-packed (pool x H*W/8), cached."""
        cached = self._state_masks.get(s)
        if cached is None:
            assert self._evaluator is not None
            masks = self._evaluator.masks(data.states[s])
            cached = np.packbits(masks.reshape(len(self._pool), -1), axis=1)
            self._state_masks[s] = cached
        return cached

    def _columns(
        self, data: ContrastiveDataset, rows: npt.NDArray[np.int64]
    ) -> npt.NDArray[np.bool_]:
        """Pool values on the given dataset rows: (len(rows) x pool)."""
        out = np.zeros((len(rows), len(self._pool)), dtype=bool)
        states = data.state_of[rows]
        for s in np.unique(states):
            sel = np.flatnonzero(states == s)
            w = data.states[s].shape[1]
            h = data.states[s].shape[0]
            bits = np.unpackbits(self._masks(data, int(s)), axis=1, count=h * w)
            cells = data.cells[rows[sel]]
            out[sel] = bits[:, cells[:, 0] * w + cells[:, 1]].T.astype(bool)
        return out

    def repair(self, request: RepairRequest) -> list[Feature]:
        data = request.data
        self._prepare(request.game, data)
        self._used |= {f.source for f in request.library}
        buckets = request.collisions.mixed[: request.top_buckets]
        if not buckets:
            return []
        rows = np.concatenate([b.rows for b in buckets]).astype(np.int64)
        bucket_of = np.concatenate([np.full(len(b.rows), i) for i, b in enumerate(buckets)])
        C, y, bucket_of, counts = _merge_rows(self._columns(data, rows), data.y[rows], bucket_of)
        Cf = C.astype(np.float32)
        priors = np.array([p.log_prior for p in self._pool])
        usable = np.array([p.text not in self._used for p in self._pool])
        chosen: list[Feature] = []
        for _ in range(self.per_round):
            errors, gini = _split_gain(Cf, y, bucket_of, counts)
            errors = np.where(usable, errors, 0)
            gini = np.where(usable, gini, 0.0)
            gain = errors.astype(np.float64) if errors.max() > 0 else gini
            top = gain.max()
            if top <= 1e-12:
                break
            near_best = usable & (gain >= self.near_best * top)
            best = int(np.argmax(np.where(near_best, priors, -np.inf)))
            p = self._pool[best]
            index = len(request.library) + len(chosen) + 1
            chosen.append(dsl_feature(p.text, p.log_prior, index, origin=f"guided-{request.round}"))
            usable[best] = False
            self._used.add(p.text)
            bucket_of = bucket_of * 2 + C[:, best]
        return chosen


def _impurity(p: npt.NDArray[np.int64], n: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """Gini impurity of a bucket in example units: 2 p n / (p + n); 0 for an empty bucket."""
    tot = p + n
    out: npt.NDArray[np.float64] = np.divide(2.0 * p * n, tot, out=np.zeros(p.shape), where=tot > 0)
    return out


def _merge_rows(
    C: npt.NDArray[np.bool_], y: npt.NDArray[np.bool_], bucket_of: npt.NDArray[np.int64]
) -> tuple[
    npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.int64], npt.NDArray[np.int64]
]:
    """Merge rows equal in every pool column, label and bucket (counts kept): most negatives are
    alike, and every later split depends on those columns only, so merged rows stay together."""
    bits = max(1, int(bucket_of.max()).bit_length())
    tag = np.stack([y, *(((bucket_of >> k) & 1).astype(bool) for k in range(bits))], axis=1)
    ids, first = bucket_ids(np.concatenate([C, tag], axis=1))
    counts = np.bincount(ids, minlength=len(first)).astype(np.int64)
    return C[first], y[first], bucket_of[first], counts


def _split_gain(
    Cf: npt.NDArray[np.float32],
    y: npt.NDArray[np.bool_],
    bucket_of: npt.NDArray[np.int64],
    counts: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """For each candidate column: errors of R*'s numerator removed, and Gini impurity removed.

    Rows are weighted by ``counts``; group sums are one matrix product (exact in float32 for
    the counts of any dataset twolip builds, well below 2**24).
    """
    _, b = np.unique(bucket_of, return_inverse=True)
    nb = int(b.max()) + 1
    group = b * 2 + y
    G = np.zeros((2 * nb, len(y)), dtype=np.float32)
    G[group, np.arange(len(y))] = counts
    ones = np.rint(G @ Cf).astype(np.int64)
    sizes = np.bincount(group, weights=counts, minlength=2 * nb).astype(np.int64)
    n1, p1 = ones[0::2], ones[1::2]
    n_tot, p_tot = sizes[0::2], sizes[1::2]
    p0, n0 = p_tot[:, None] - p1, n_tot[:, None] - n1
    errors = np.minimum(p_tot, n_tot).sum() - (np.minimum(p1, n1) + np.minimum(p0, n0)).sum(axis=0)
    gini = _impurity(p_tot, n_tot).sum() - (_impurity(p1, n1) + _impurity(p0, n0)).sum(axis=0)
    return errors, gini
