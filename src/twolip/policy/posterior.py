"""Scoring candidate rules and keeping a weighted particle posterior (Section 3.3, Appendix A).

``log p(h | D) = log p(D | h) + log p(h) + const`` with

* the likelihood, one of two (``PosteriorSettings.likelihood``):

  - ``"example"``, the soft likelihood of A.2: a rule that rejects a positive example pays
    ``log eps_fn`` instead of ``log(1 - eps_fn)``, one that allows a negative pays
    ``log eps_fp`` instead of ``log(1 - eps_fp)``, each scaled by the example weight;
  - ``"state"``, the policy likelihood of the authors' code: per demonstrated state, the
    probability that the rule's policy clicks the expert's cell. A rule that allows the
    expert's cell among ``|A|`` allowed cells scores ``log(1 - eps) - beta * log |A|``; one
    that rejects it scores ``log eps - log(cells it rejects)``. A rule that abstains (allows
    nothing) in a state where the expert acted pays the full rejection price there, however
    few literals it has. Each state counts with the weight of its positive examples;

* the prior of A.3 plus the LPP feature prior: ``-alpha * complexity(h)`` plus
  ``feature_prior_weight`` times the feature log-prior of every literal occurrence. It is always
  computed (the reference code's default overwrote every prior with a constant).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError
from twolip.features.collisions import bucket_ids
from twolip.policy.dnf import DNF, FALSE, RuleSet
from twolip.policy.rows import group_sums
from twolip.settings_checks import check_choice, check_integer, check_number

FloatArray = npt.NDArray[np.float64]
LikelihoodName = Literal["example", "state"]
LIKELIHOODS: tuple[LikelihoodName, ...] = ("example", "state")


@dataclass(frozen=True)
class PosteriorSettings:
    """Knobs of the posterior.

    ``eps_fn`` / ``eps_fp`` are the probabilities that a label disagrees with a correct rule on
    a positive / negative example (A.2). With the default 0.01 each mistake costs
    ``log(0.99 / 0.01) ~ 4.6`` nats times its weight, i.e. about as much as 4.6 units of
    complexity at ``alpha = 1``. Lower ``eps_fn`` than ``eps_fp`` to make rejecting an expert
    action costlier than allowing an alternative. Both must lie in (0, 0.5): at 0.5 the labels
    carry no information.
    """

    eps_fn: float = 0.01
    eps_fp: float = 0.01
    alpha: float = 1.0
    """Structural prior strength: log-prior ``-alpha * complexity`` (A.3)."""
    num_particles: int = 25
    feature_prior_weight: float = 1.0
    """Multiplies the summed feature log-priors of a rule's literal occurrences."""
    likelihood: LikelihoodName = "example"
    """``"example"`` (A.2, per example) or ``"state"`` (per state: does the rule's policy click
    the expert's cell?). The state likelihood reads ``eps_fn`` as its ``eps``."""
    beta: float = 1.0
    """State likelihood only: how strongly allowing many cells dilutes the expert's click."""

    def __post_init__(self) -> None:  # the learner's own checks, for direct users of these
        check_choice("likelihood", self.likelihood, LIKELIHOODS)
        for name in ("eps_fn", "eps_fp"):
            check_number(name, getattr(self, name), 0.0, 0.5, low_open=True)
        for name in ("alpha", "feature_prior_weight", "beta"):
            check_number(name, getattr(self, name), 0.0)
        check_integer("num_particles", self.num_particles, 1)


def _check_data(
    X: np.ndarray, y: np.ndarray, w: np.ndarray
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], FloatArray]:
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2-D (examples, features) matrix, got shape {X.shape}")
    y = np.asarray(y)
    w = np.asarray(w, dtype=np.float64)
    n = X.shape[0]
    if y.shape != (n,) or w.shape != (n,):
        raise ValueError(f"y and w must have shape ({n},), got {y.shape} and {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("example weights must be finite and non-negative")
    return X.astype(np.bool_, copy=False), y.astype(np.bool_, copy=False), w


def _used_columns(particles: Sequence[DNF], X: np.ndarray) -> list[int]:
    """The columns any of ``particles`` reads (sorted), checked against the width of ``X``."""
    used = sorted({j for p in particles for j in p.features})
    if used and used[-1] >= X.shape[1]:
        raise ValueError(f"a particle reads feature {used[-1]} but X has {X.shape[1]} columns")
    return used


def log_likelihood(
    particles: Sequence[DNF],
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    eps_fn: float,
    eps_fp: float,
) -> FloatArray:
    """``sum_i w_i log p(y_i | h(x_i))`` for every particle (A.2), shape ``(K,)``.

    Only the columns the particles read matter, so rows are first merged into buckets over
    those columns (with their positive and negative weight summed) and every particle is
    evaluated once per bucket.
    """
    X, y, w = _check_data(X, y, w)
    for name, eps in (("eps_fn", eps_fn), ("eps_fp", eps_fp)):
        if not 0.0 < eps < 1.0:
            raise InvalidSettingsError(f"{name} must be in (0, 1), got {eps}")
    used = _used_columns(particles, X)
    Xu = X[:, used]
    ids, first = bucket_ids(Xu)
    n_buckets = len(first)
    w_pos = np.bincount(ids, weights=w * y, minlength=n_buckets)
    w_neg = np.bincount(ids, weights=w * ~y, minlength=n_buckets)
    H = RuleSet(particles).evaluate(Xu[first], features=used)  # (buckets, K) bool
    W_pos, W_neg = float(w_pos.sum()), float(w_neg.sum())
    tp = np.empty(len(particles))
    fp = np.empty(len(particles))
    step = max(1, (1 << 22) // max(1, n_buckets))  # bounds the float copy of H to 32 MB
    for k0 in range(0, len(particles), step):
        Hk = H[:, k0 : k0 + step].astype(np.float64)
        tp[k0 : k0 + step] = w_pos @ Hk
        fp[k0 : k0 + step] = w_neg @ Hk  # weight of negatives each particle allows
    fn = np.maximum(W_pos - tp, 0.0)  # weight of positives each particle rejects
    log_fn, log_tp = math.log(eps_fn), math.log1p(-eps_fn)
    log_fp, log_tn = math.log(eps_fp), math.log1p(-eps_fp)
    out: FloatArray = (
        W_pos * log_tp + fn * (log_fn - log_tp) + W_neg * log_tn + fp * (log_fp - log_tn)
    )
    return out


@dataclass(frozen=True)
class _StateTable:
    """The cells of each (state, bucket of identical rows) pair, one entry per pair present:
    its state and bucket, how many of its cells are positive and how many there are."""

    state: npt.NDArray[np.int64]
    bucket: npt.NDArray[np.int64]
    pos: FloatArray
    every: FloatArray
    n_states: int

    def per_state(self, cells: FloatArray, H: FloatArray) -> FloatArray:
        """``(states, K)``: per state, ``cells`` (pos or every) summed over the pairs whose
        bucket each rule of ``H`` (buckets x K, 0/1) allows."""
        return group_sums(H, self.state, self.n_states, cells, rows=self.bucket)


def _state_tables(
    Xu: npt.NDArray[np.bool_],
    y: npt.NDArray[np.bool_],
    w: FloatArray,
    groups: np.ndarray,
    counts: np.ndarray | None,
) -> tuple[_StateTable, npt.NDArray[np.intp], FloatArray]:
    """The (state, bucket of identical rows of ``Xu``) table; each bucket's first row; and each
    state's weight (the summed weight of its positive examples)."""
    g = np.asarray(groups)
    if g.shape != y.shape:
        raise ValueError(f"groups must give one state per example, shape {y.shape}, got {g.shape}")
    _, g = np.unique(g, return_inverse=True)
    g = g.ravel().astype(np.int64)
    c = np.ones(len(y)) if counts is None else np.asarray(counts, dtype=np.float64)
    if c.shape != y.shape or not np.all(np.isfinite(c)) or np.any(c <= 0):
        raise ValueError("counts must be one finite positive number per example")
    ids, first = bucket_ids(Xu)
    n_states, n_buckets = (int(g.max()) + 1 if len(g) else 0), len(first)
    pairs, entry = np.unique(g * n_buckets + ids.astype(np.int64), return_inverse=True)
    entry = entry.ravel()
    table = _StateTable(
        pairs // max(n_buckets, 1),
        pairs % max(n_buckets, 1),
        np.bincount(entry, weights=c * y, minlength=len(pairs)).astype(np.float64),
        np.bincount(entry, weights=c, minlength=len(pairs)).astype(np.float64),
        n_states,
    )
    state_w = np.bincount(g, weights=w * y, minlength=n_states).astype(np.float64)
    return table, first, state_w


def state_log_likelihood(
    particles: Sequence[DNF],
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    groups: np.ndarray,
    eps: float,
    beta: float,
    counts: np.ndarray | None = None,
) -> FloatArray:
    """``sum_s w_s log p(expert's click in s | h)`` for every particle, shape ``(K,)``.

    ``groups[i]`` is the state of example ``i``; ``counts[i]`` how many cells the example stands
    for (default 1). With ``tp`` positive and ``na`` allowed cells of the state's ``n``, a rule
    scores ``log(1 - eps) + log tp - beta * log na`` when ``tp > 0`` and
    ``log eps - log max(1, n - na)`` otherwise.
    """
    X, y, w = _check_data(X, y, w)
    if not 0.0 < eps < 1.0:
        raise InvalidSettingsError(f"eps must be in (0, 1), got {eps}")
    used = _used_columns(particles, X)
    Xu = X[:, used]
    table, first, state_w = _state_tables(Xu, y, w, groups, counts)
    H = RuleSet(particles).evaluate(Xu[first], features=used).astype(np.float64)
    tp = table.per_state(table.pos, H)  # (states, K)
    na = table.per_state(table.every, H)
    n = np.bincount(table.state, weights=table.every, minlength=table.n_states).reshape(-1, 1)
    allowed = tp > 0
    ll = np.where(
        allowed,
        math.log1p(-eps) + np.log(np.where(allowed, tp, 1.0)) - beta * np.log(np.maximum(na, 1.0)),
        math.log(eps) - np.log(np.maximum(n - na, 1.0)),
    )
    out: FloatArray = state_w @ ll
    return out


def state_likelihood_bound(
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    groups: np.ndarray,
    eps: float,
    beta: float,
    counts: np.ndarray | None = None,
) -> float:
    """An upper bound on :func:`state_log_likelihood` for any rule over the columns of ``X``.

    ``log tp - beta log na`` is at most ``log(tp / na)`` when ``beta >= 1`` (``na >= 1``), and
    ``tp / na`` is at most the best positive fraction of one bucket of the state; with
    ``beta < 1`` it is at most ``(1 - beta) log tp``. A rejection scores at most ``log eps``.
    """
    X, y, w = _check_data(X, y, w)
    table, _, state_w = _state_tables(X, y, w, groups, counts)
    best = np.zeros(table.n_states)
    np.maximum.at(best, table.state, table.pos / table.every)
    if beta >= 1.0:
        allow = math.log1p(-eps) + np.log(np.maximum(best, 1e-300))
    else:
        positives = np.bincount(table.state, weights=table.pos, minlength=table.n_states)
        allow = math.log1p(-eps) + (1.0 - beta) * np.log(np.maximum(positives, 1.0))
    bound = np.where(best > 0, np.maximum(allow, math.log(eps)), math.log(eps))
    return float(state_w @ bound)


def log_prior(particle: DNF, feature_log_priors: np.ndarray, settings: PosteriorSettings) -> float:
    """``-alpha * complexity + feature_prior_weight * sum`` of literal feature log-priors."""
    lp = np.asarray(feature_log_priors, dtype=np.float64)
    idx = particle.literal_array[:, 0]
    if len(idx) and particle.features[-1] >= len(lp):
        raise ValueError(
            f"the rule reads feature {particle.features[-1]} but only {len(lp)} priors given"
        )
    feature_term = float(lp[idx].sum())
    return -settings.alpha * particle.complexity() + settings.feature_prior_weight * feature_term


@dataclass
class Posterior:
    """Kept particles, best first, with normalized weights and the scores behind them."""

    particles: list[DNF]
    weights: FloatArray
    log_posteriors: FloatArray
    log_likelihoods: FloatArray
    log_priors: FloatArray

    def map_particle(self) -> DNF:
        """The highest-posterior rule (ties already resolved by :func:`infer_posterior`)."""
        return self.particles[0]


def likelihood_bound(
    X: np.ndarray, y: np.ndarray, w: np.ndarray, eps_fn: float, eps_fp: float
) -> float:
    """The highest :func:`log_likelihood` any rule over the columns of ``X`` can reach.

    A rule labels a whole bucket of identical rows alike, so each bucket costs at least the
    cheaper of rejecting its positives and allowing its negatives (the weighted, soft form of
    the collision bound R*).
    """
    X, y, w = _check_data(X, y, w)
    log_fn, log_tp = math.log(eps_fn), math.log1p(-eps_fn)
    log_fp, log_tn = math.log(eps_fp), math.log1p(-eps_fp)
    ids, first = bucket_ids(X)
    w_pos = np.bincount(ids, weights=w * y, minlength=len(first))
    w_neg = np.bincount(ids, weights=w * ~y, minlength=len(first))
    cost = np.minimum(w_pos * (log_tp - log_fn), w_neg * (log_tn - log_fp))
    return float(w_pos.sum() * log_tp + w_neg.sum() * log_tn - cost.sum())


def infer_posterior(
    candidates: Sequence[DNF],
    X: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    feature_log_priors: np.ndarray,
    settings: PosteriorSettings,
    *,
    groups: np.ndarray | None = None,
    counts: np.ndarray | None = None,
) -> Posterior:
    """Score distinct candidates, keep the best ``num_particles``, softmax their log-posteriors.

    Order (and so the MAP and which particles survive the cut) is by log-posterior descending,
    then complexity ascending, then the canonical clause order (the order of ``to_json``).

    Candidates are scored in batches, most promising prior first, and scoring stops once even
    :func:`likelihood_bound` added to the best remaining prior cannot reach the current
    ``num_particles``-th best posterior: the result is the same as scoring everything, but the
    huge rules unpruned trees grow on weak feature prefixes are rarely evaluated.

    The state likelihood (``settings.likelihood == "state"``) needs ``groups``, the state of
    every example, and optionally ``counts`` (see :func:`state_log_likelihood`).
    """
    unique = list(dict.fromkeys(candidates))
    if not unique:
        raise ValueError("no candidate policies to score; propose_particles returned nothing")
    lfp = np.asarray(feature_log_priors, dtype=np.float64)
    if lfp.ndim != 1 or not np.all(np.isfinite(lfp)):
        raise ValueError("feature log-priors must be a 1-D array of finite numbers")
    X, y, w = _check_data(X, y, w)
    K = settings.num_particles
    lpr = np.array([log_prior(p, lfp, settings) for p in unique], dtype=np.float64)
    if settings.likelihood == "state":
        if groups is None:
            raise ValueError("the state likelihood needs groups= (the state of every example)")
        state_groups = groups

        def score(rules: list[DNF]) -> FloatArray:
            return state_log_likelihood(
                rules, X, y, w, state_groups, settings.eps_fn, settings.beta, counts
            )

        best_ll = state_likelihood_bound(
            X, y, w, state_groups, settings.eps_fn, settings.beta, counts
        )
    else:

        def score(rules: list[DNF]) -> FloatArray:
            return log_likelihood(rules, X, y, w, settings.eps_fn, settings.eps_fp)

        best_ll = likelihood_bound(X, y, w, settings.eps_fn, settings.eps_fp)
    queue = sorted(range(len(unique)), key=lambda i: (-lpr[i], unique[i].complexity()))
    ll = np.full(len(unique), -np.inf)
    scored: list[int] = []
    batch = max(64, K)
    for start in range(0, len(queue), batch):
        if len(scored) >= K:
            kth = np.partition(ll[scored] + lpr[scored], -K)[-K]
            ceiling = lpr[queue[start]] + best_ll
            if ceiling + 1e-9 * (1.0 + abs(ceiling)) < kth:
                break
        chunk = queue[start : start + batch]
        ll[chunk] = score([unique[i] for i in chunk])
        scored.extend(chunk)
    lpost = ll + lpr
    rank = sorted(scored, key=lambda i: (-lpost[i], unique[i].complexity(), unique[i].clauses))[:K]
    kept = lpost[rank]
    best = float(kept.max())
    if not math.isfinite(best):  # exp(-inf - -inf) would make every weight NaN
        raise InvalidSettingsError(
            f"no candidate rule has a finite log posterior (the best is {best}): the prior "
            f"(alpha={settings.alpha:g}, feature_prior_weight={settings.feature_prior_weight:g}) "
            "or the likelihood (the example weights) overflows for every particle; lower alpha "
            "or feature_prior_weight, or scale the example weights down"
        )
    z = np.exp(kept - best)
    return Posterior(
        particles=[unique[i] for i in rank],
        weights=z / z.sum(),
        log_posteriors=kept,
        log_likelihoods=ll[rank],
        log_priors=lpr[rank],
    )


def consistent_rules(
    particles: list[DNF], weights: npt.NDArray[np.float64], positives: npt.NDArray[np.bool_]
) -> tuple[list[DNF], npt.NDArray[np.float64]]:
    """The particles that allow every row of ``positives`` (the expert's clicks), their weights
    renormalized; the rule that allows nothing when none does."""
    keep = [k for k, p in enumerate(particles) if bool(p.evaluate(positives).all())]
    if not keep or not weights[keep].sum() > 0:
        return [FALSE], np.ones(1)
    w = weights[keep]
    return [particles[k] for k in keep], w / w.sum()
