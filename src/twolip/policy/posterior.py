"""Scoring candidate rules and keeping a weighted particle posterior (Section 3.3, Appendix A).

``log p(h | D) = log p(D | h) + log p(h) + const`` with

* the soft likelihood of A.2: a rule that rejects a positive example pays ``log eps_fn``
  instead of ``log(1 - eps_fn)``, one that allows a negative pays ``log eps_fp`` instead of
  ``log(1 - eps_fp)``, each scaled by the example weight;
* the prior of A.3 plus the LPP feature prior: ``-alpha * complexity(h)`` plus
  ``feature_prior_weight`` times the feature log-prior of every literal occurrence. It is always
  computed (the reference code's default overwrote every prior with a constant).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError
from twolip.features.collisions import bucket_ids
from twolip.policy.dnf import DNF, RuleSet

FloatArray = npt.NDArray[np.float64]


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

    def __post_init__(self) -> None:
        for name in ("eps_fn", "eps_fp"):
            v = getattr(self, name)
            if not 0.0 < v < 0.5:
                raise InvalidSettingsError(f"{name} must be in (0, 0.5), got {v}")
        for name in ("alpha", "feature_prior_weight"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InvalidSettingsError(f"{name} must be finite and >= 0, got {v}")
        if isinstance(self.num_particles, bool) or self.num_particles < 1:
            raise InvalidSettingsError(
                f"num_particles must be an integer >= 1, got {self.num_particles}"
            )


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
    used = sorted({j for p in particles for j in p.features})
    if used and used[-1] >= X.shape[1]:
        raise ValueError(f"a particle reads feature {used[-1]} but X has {X.shape[1]} columns")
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
) -> Posterior:
    """Score distinct candidates, keep the best ``num_particles``, softmax their log-posteriors.

    Order (and so the MAP and which particles survive the cut) is by log-posterior descending,
    then complexity ascending, then the canonical clause order (the order of ``to_json``).

    Candidates are scored in batches, most promising prior first, and scoring stops once even
    :func:`likelihood_bound` added to the best remaining prior cannot reach the current
    ``num_particles``-th best posterior: the result is the same as scoring everything, but the
    huge rules unpruned trees grow on weak feature prefixes are rarely evaluated.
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
        ll[chunk] = log_likelihood(
            [unique[i] for i in chunk], X, y, w, settings.eps_fn, settings.eps_fp
        )
        scored.extend(chunk)
    lpost = ll + lpr
    rank = sorted(scored, key=lambda i: (-lpost[i], unique[i].complexity(), unique[i].clauses))[:K]
    kept = lpost[rank]
    z = np.exp(kept - kept.max())
    return Posterior(
        particles=[unique[i] for i in rank],
        weights=z / z.sum(),
        log_posteriors=kept,
        log_likelihoods=ll[rank],
        log_priors=lpr[rank],
    )
