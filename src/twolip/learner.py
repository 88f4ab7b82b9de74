"""The second level of TwoLIP as an estimator: a featurized library -> posterior policy.

``PolicyLearner(...).fit(game, demos, data, featurized)`` takes the contrastive dataset and the
library already evaluated and filtered on it (level 1, :mod:`twolip.features.featurize`),
proposes decision-tree particles on prefixes of the library in prior order, scores them by the
soft likelihood and the structural prior, and keeps the top K.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset, Demonstration
from twolip.errors import NoFeaturesError
from twolip.features.featurize import Featurized
from twolip.features.library import Feature, click_token_columns
from twolip.games import Game
from twolip.policy.compress import compress
from twolip.policy.dnf import DNF
from twolip.policy.learned import LearnedPolicy
from twolip.policy.learner_checks import check_fit_inputs, check_learner_settings
from twolip.policy.mixture import with_backoff
from twolip.policy.posterior import (
    LikelihoodName,
    Posterior,
    PosteriorSettings,
    consistent_rules,
    infer_posterior,
    log_likelihood,
    log_prior,
    state_log_likelihood,
)
from twolip.policy.rows import aggregate_rows, aggregate_state_rows
from twolip.policy.simplify import simplify
from twolip.policy.trees import partitioned_rule, propose_particles

log = logging.getLogger(__name__)

Progress = Callable[[str], None]


FEW_SHOT: dict[str, Any] = {
    "likelihood": "state",
    "eps_fn": 1e-10,
    "alpha": 0.0,
    "feature_prior_weight": 0.1,
    "act": "normalized",
    "cut_depth": 0,
    "balance": "plain",
    "backoff": 1e-6,
    "token_trees": True,
    "compress": 1,
}
"""Level-2 settings for few (2-5) demonstrations, chosen on generated instances by
``studies/study_fewshot.py`` (never on the canonical test split): the per-state policy
likelihood with a near-hard eps, no structural prior beyond a tenth of the features' own,
whole trees fit on plain weights, each particle's weight spread over the cells it allows, and a
backup posterior of balanced, cut trees where the main one admits nothing, one more rule grown
per clicked token (``token_trees``) and the MAP rule's clauses re-induced (``compress``). The
last two lift 2-5 demonstrations from 698 to 777 of 1500 for the oracle and 826 to 836 for the
guided proposer (Chase most: oracle 39 -> 106, guided 73 -> 88), with MAP rules about half as
long; with 1 demonstration guided is unchanged and the oracle 164 -> 154 of 500. With 10
demonstrations the
class defaults do better, so :class:`twolip.pipeline.LearnSettings` applies these only up to
``few_shot_max_demos``."""


@dataclass(frozen=True)
class _Candidates:
    """One learner's tree candidates on a dataset and their posterior, with what adding rules
    to them needs (the aggregated rows, the prior order, the tree and posterior settings)."""

    Xa: npt.NDArray[np.bool_]
    ya: npt.NDArray[np.bool_]
    wa: npt.NDArray[np.float64]
    log_priors: npt.NDArray[np.float64]
    order: list[int]
    trees: dict[str, Any]
    settings: PosteriorSettings
    run: Callable[[list[DNF]], Posterior]
    likelihood: Callable[[list[DNF]], npt.NDArray[np.float64]]
    candidates: list[DNF]
    posterior: Posterior


@dataclass
class PolicyLearner:
    """Bayesian inference over DNF policies of a feature library (paper Section 3.3, App. A)."""

    num_particles: int = 25
    eps_fn: float = 1e-4
    """Rejecting the expert's click is the costly mistake (A.2); chosen on generated
    instances by studies/tune_posterior.py, never on the canonical test split."""
    eps_fp: float = 0.01
    alpha: float = 1.0
    feature_prior_weight: float = 1.0
    likelihood: LikelihoodName = "example"
    """``"example"`` (A.2) or ``"state"`` (the policy likelihood; see
    :mod:`twolip.policy.posterior`)."""
    beta: float = 1.0
    act: str = "admissibility"
    """How the posterior acts: ``"admissibility"`` (A.5) or ``"normalized"`` (each particle's
    weight spread over the cells it allows); see :class:`twolip.policy.mixture.MixturePolicy`."""
    require_consistent: bool = False
    """Act only by rules that allow every expert click of the demonstrations, and by none
    (the policy allows no cell) where no candidate does: the original LPP code's hard
    likelihood, which finds no policy then. Recorded in a model's settings only when on."""
    ties: str = "random"
    """How acting breaks exact ties: ``"random"``, or ``"first"`` (the first cell in row-major
    order, and cell (0, 0) where no particle allows anything: the reference LPP code's argmax);
    :data:`twolip.policy.mixture.TIE_MODES`. Recorded in a model's settings only when not
    ``"random"``, so models and sweep records made before it existed are unchanged."""
    tree_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    prefix_sizes: tuple[int, ...] | None = None
    prefix_step: int | None = None
    """None: Fibonacci prefix sizes; k: every k-th prefix (the reference code's 10)."""
    max_depth: int | None = None
    backoff: float = 1e-6
    """Share of weight given to a backup posterior of balanced, cut trees (0: none), which acts
    where the main posterior admits no cell; see :func:`with_backoff`. With the class's other
    defaults the backup is the same posterior without the token-grown rule, which then acts
    only where that rule admits nothing."""
    simplify: int = 0
    """Greedily shorten the best ``simplify`` particles (0: off); see :mod:`twolip.policy.simplify`."""
    compress: int = 1
    """Re-induce the clauses of the best ``compress`` particles (0: off), adding the shorter
    rules that fit at least as well as candidates; see :mod:`twolip.policy.compress`. Chosen
    on generated instances by ``studies/study_fewshot.py`` (``studies/results/fewshot/``): with 10
    demonstrations 1 beats 0 (oracle 79 vs 71, guided 97 vs 96 of 100) with MAP rules of 6-48
    literals instead of 7-158. With the token-grown rule it no longer helps the oracle DSL's
    2000 programs, which skip it above 5 demonstrations
    (:attr:`twolip.pipeline.LearnSettings.oracle_compress`)."""
    token_trees: bool = True
    """Also propose one rule grown per clicked token (:func:`twolip.policy.trees.partitioned_rule`
    over the library's "the clicked cell holds t" programs), in the final fit and the held-out
    checks (not in the guided proposer's screening posteriors). Chosen on generated instances
    (``studies/study_fewshot.py``, ``studies/results/fewshot/``): in the few-shot settings, and with 10
    demonstrations together with ``backoff`` (oracle 422 vs 398
    and 427 vs 398 of 500 on two sets of 100 fresh instances, the guided proposer tied; alone
    it trades ReachForTheStar for Chase)."""
    compress_split: int = 0
    """Re-induction may split a clause in two by one of its best-prior ``compress_split``
    features (0: no splits)."""
    compress_tolerance: float = 0.0
    """Re-induction takes the best-prior literal among those excluding at least this fraction
    less than the best one."""
    cut_depth: int = 8
    """Each tree is also offered cut at depths 1..cut_depth (0: whole trees only)."""
    balance: str = "balanced"
    """Class weighting of the trees: ``"balanced"``, ``"plain"`` or ``"both"``
    (:data:`twolip.policy.trees.BALANCE_MODES`)."""
    tree_learner: str = "cart"
    """What grows the trees (:data:`twolip.policy.trees.TREE_LEARNERS`): ``"cart"``, all of a
    fit's trees at once (:mod:`twolip.policy.cart`), or ``"sklearn"``, scikit-learn's, one by
    one, as the original LPP code. Recorded in a model's settings only when not ``"sklearn"``,
    which models made before the choice existed used."""
    seed: int = 0

    policy_: LearnedPolicy | None = field(default=None, init=False, repr=False)
    featurized_: Featurized | None = field(default=None, init=False, repr=False)
    dataset_: ContrastiveDataset | None = field(default=None, init=False, repr=False)

    def settings(self) -> dict[str, Any]:
        return {
            "num_particles": self.num_particles,
            "eps_fn": self.eps_fn,
            "eps_fp": self.eps_fp,
            "alpha": self.alpha,
            "feature_prior_weight": self.feature_prior_weight,
            "likelihood": self.likelihood,
            "beta": self.beta,
            "act": self.act,
            **({} if self.ties == "random" else {"ties": self.ties}),
            **({"require_consistent": True} if self.require_consistent else {}),
            "tree_seeds": list(self.tree_seeds),
            "prefix_sizes": None if self.prefix_sizes is None else list(self.prefix_sizes),
            "prefix_step": self.prefix_step,
            "max_depth": self.max_depth,
            "cut_depth": self.cut_depth,
            "simplify": self.simplify,
            "compress": self.compress,
            "token_trees": self.token_trees,
            "compress_split": self.compress_split,
            "compress_tolerance": self.compress_tolerance,
            "backoff": self.backoff,
            "balance": self.balance,
            **({} if self.tree_learner == "sklearn" else {"tree_learner": self.tree_learner}),
            "seed": self.seed,
        }

    def check_settings(self) -> PolicyLearner:
        """This learner if every setting is one it accepts; else :class:`InvalidSettingsError`
        naming the first bad one. ``infer`` (and so ``fit``) calls it before any tree grows."""
        check_learner_settings(self)
        return self

    def single_seed(self) -> PolicyLearner:
        """This learner with only its first tree seed, for the many quick posteriors of
        screening and validation: seeds only break ties between equally good splits."""
        return replace(self, tree_seeds=self.tree_seeds[:1])

    def infer(
        self,
        X: npt.NDArray[np.bool_],
        y: npt.NDArray[np.bool_],
        w: npt.NDArray[np.float64],
        log_priors: npt.NDArray[np.float64],
        progress: Progress | None = None,
        *,
        groups: npt.NDArray[np.int64] | None = None,
        partitions: Sequence[int] = (),
    ) -> tuple[Posterior, int]:
        """The posterior over rules of the columns of ``X`` (and how many candidates were
        scored): tree particles on prefixes in prior order, kept by the likelihood and the
        prior. ``fit`` and the guided proposer's screening and validation all use this.
        ``groups`` (the state of every example) is needed by the state likelihood;
        ``partitions`` (with ``token_trees``) are the click-token columns."""
        say = progress or log.debug
        return self._refine(self._candidates(X, y, w, log_priors, say, groups), partitions, say)

    def _candidates(
        self,
        X: npt.NDArray[np.bool_],
        y: npt.NDArray[np.bool_],
        w: npt.NDArray[np.float64],
        log_priors: npt.NDArray[np.float64],
        say: Progress,
        groups: npt.NDArray[np.int64] | None,
    ) -> _Candidates:
        """The tree candidates and their posterior, before any rule is added to them."""
        self.check_settings()  # refused before learning, not when the policy first acts
        order = np.argsort(-log_priors, kind="stable")
        Xa, ya, wa = aggregate_rows(X, y, w)
        log.debug(f"rows: {len(y)} examples, {len(ya)} distinct (feature vector, label) rows")
        trees: dict[str, Any] = {
            "prefix_sizes": self.prefix_sizes,
            "prefix_step": self.prefix_step,
            "seeds": self.tree_seeds,
            "max_depth": self.max_depth,
            "cut_depth": self.cut_depth,
            "balance": self.balance,
            "learner": self.tree_learner,
        }
        candidates = propose_particles(Xa, ya, wa, order.tolist(), **trees)
        log.debug(f"particles: {len(candidates)} distinct candidate policies")
        settings = PosteriorSettings(
            eps_fn=self.eps_fn,
            eps_fp=self.eps_fp,
            alpha=self.alpha,
            num_particles=self.num_particles,
            feature_prior_weight=self.feature_prior_weight,
            likelihood=self.likelihood,
            beta=self.beta,
        )
        if self.likelihood == "state":
            if groups is None:
                raise ValueError("the state likelihood needs groups= (the state of every example)")
            Xs, ys, ws, gs, cs = aggregate_state_rows(X, y, w, np.asarray(groups))

            def run(rules: list[DNF]) -> Posterior:
                return infer_posterior(
                    rules, Xs, ys, ws, log_priors, settings, groups=gs, counts=cs
                )

            def likelihood(rules: list[DNF]) -> npt.NDArray[np.float64]:
                return state_log_likelihood(rules, Xs, ys, ws, gs, self.eps_fn, self.beta, cs)
        else:

            def run(rules: list[DNF]) -> Posterior:
                return infer_posterior(rules, Xa, ya, wa, log_priors, settings)

            def likelihood(rules: list[DNF]) -> npt.NDArray[np.float64]:
                return log_likelihood(rules, Xa, ya, wa, self.eps_fn, self.eps_fp)

        return _Candidates(
            Xa,
            ya,
            wa,
            log_priors,
            order.tolist(),
            trees,
            settings,
            run,
            likelihood,
            candidates,
            run(candidates),
        )

    def _refine(
        self, base: _Candidates, partitions: Sequence[int], say: Progress
    ) -> tuple[Posterior, int]:
        """``base``'s posterior with this learner's added rules: the token-grown rule, the
        simplified and the re-induced ones (each only when switched on)."""
        Xa, ya, wa, log_priors = base.Xa, base.ya, base.wa, base.log_priors
        candidates, posterior, run = base.candidates, base.posterior, base.run
        if self.token_trees and partitions:
            best_one = replace(base.settings, likelihood="example", num_particles=1)

            def pick(rules: list[DNF], rows: npt.NDArray[np.bool_]) -> DNF:
                return infer_posterior(
                    rules, Xa[rows], ya[rows], wa[rows], log_priors, best_one
                ).map_particle()

            grown = partitioned_rule(Xa, ya, wa, base.order, partitions, pick, **base.trees)
            if grown is not None:
                candidates, posterior = self._with_extra(candidates, [grown], posterior, run)
                log.debug("token trees: one rule grown per clicked token offered")
        if self.simplify > 0:

            def objective(rules: list[DNF]) -> npt.NDArray[np.float64]:
                priors = [log_prior(r, log_priors, base.settings) for r in rules]
                return base.likelihood(rules) + np.asarray(priors, dtype=np.float64)

            shorter = simplify(posterior.particles[: self.simplify], objective)
            candidates, posterior = self._with_extra(candidates, shorter, posterior, run)
            log.debug("simplified: shorter rules offered")
        if self.compress > 0:
            shorter = compress(
                posterior.particles[: self.compress],
                Xa,
                ya,
                wa,
                log_priors,
                alpha=self.alpha,
                feature_prior_weight=self.feature_prior_weight,
                split=self.compress_split,
                tolerance=self.compress_tolerance,
                keep=partitions if self.token_trees else (),
            )
            candidates, posterior = self._with_extra(candidates, shorter, posterior, run)
            log.debug("compressed: re-induced rules offered")
        return posterior, len(candidates)

    @staticmethod
    def _with_extra(
        candidates: list[DNF],
        extra: Sequence[DNF],
        posterior: Posterior,
        run: Callable[[list[DNF]], Posterior],
    ) -> tuple[list[DNF], Posterior]:
        """The candidates with the new rules among ``extra`` added, and their posterior (the
        same posterior when none is new)."""
        known = set(candidates)
        new = [r for r in dict.fromkeys(extra) if r not in known]
        if not new:
            return candidates, posterior
        combined = candidates + new
        return combined, run(combined)

    def partitions(self, library: Sequence[Feature], tokens: Sequence[str]) -> list[int]:
        """The click-token columns ``infer`` grows token rules on (none without
        ``token_trees``)."""
        return click_token_columns(library, tokens) if self.token_trees else []

    def acting_rules(
        self,
        X: npt.NDArray[np.bool_],
        y: npt.NDArray[np.bool_],
        w: npt.NDArray[np.float64],
        log_priors: npt.NDArray[np.float64],
        progress: Progress | None = None,
        *,
        groups: npt.NDArray[np.int64] | None = None,
        partitions: Sequence[int] = (),
    ) -> tuple[list[DNF], npt.NDArray[np.float64], int]:
        """The rules and weights the learned policy acts by: the posterior of :meth:`infer`,
        mixed with the backup posterior when ``backoff`` is on (and how many candidates were
        scored). ``fit`` and the held-out check both use it, so a library is validated by
        the policy it would give."""
        say = progress or log.debug
        base = self._candidates(X, y, w, log_priors, say, groups)
        posterior, num_candidates = self._refine(base, partitions, say)
        particles = list(posterior.particles)
        weights = np.asarray(posterior.weights, dtype=np.float64)
        if self.backoff > 0:
            learner = replace(self, balance="balanced", cut_depth=8, backoff=0.0)
            if (learner.balance, learner.cut_depth) != (self.balance, self.cut_depth):
                base = learner._candidates(X, y, w, log_priors, say, groups)
            # else: the same trees and posterior settings, so the same candidates (the class
            # defaults): the backup differs only in the rules added to them
            backup, _ = learner._refine(base, (), say)
            particles, weights = with_backoff(
                particles, weights, backup.particles, backup.weights, self.backoff
            )
        if self.require_consistent:
            particles, weights = consistent_rules(particles, weights, X[y])
        return particles, weights, num_candidates

    def fit(
        self,
        game: Game,
        demos: Sequence[Demonstration],
        data: ContrastiveDataset,
        featurized: Featurized,
        *,
        progress: Progress | None = None,
        extra_stats: dict[str, Any] | None = None,
    ) -> PolicyLearner:
        """Learn the posterior from ``featurized`` (computed on ``data``, the dataset of
        ``demos``); the result is in ``self.policy_``."""
        check_fit_inputs(game, demos, data, featurized)  # the settings: in infer, below
        say = progress or log.debug
        t0 = time.perf_counter()
        kept = featurized.library
        log.debug(
            f"features: {len(kept)} kept of {len(featurized.verdicts)}; "
            f"R* = {featurized.collisions.r_star:.4f}, {featurized.collisions.n_mixed} mixed buckets"
        )
        if len(kept) == 0:
            raise NoFeaturesError(
                "no feature survived filtering: every feature was constant, duplicated or failed "
                "on the demonstrations; see the verdicts"
            )
        log_priors = np.array([f.log_prior for f in kept], dtype=np.float64)
        particles, weights, num_candidates = self.acting_rules(
            featurized.X,
            data.y,
            data.w,
            log_priors,
            say,
            groups=data.state_of,
            partitions=self.partitions(kept, game.tokens),
        )
        stats: dict[str, Any] = {
            "examples": len(data),
            "positives": data.num_positive,
            "states": len(data.states),
            "equivalent_dropped": data.equivalent_dropped,
            "reordered_dropped": data.reordered_dropped,
            "features_offered": len(featurized.verdicts),
            "features_kept": len(kept),
            "r_star": featurized.collisions.r_star,
            "mixed_buckets": featurized.collisions.n_mixed,
            "collision_pairs": featurized.collisions.n_pairs,
            "candidates": num_candidates,
            "learn_seconds": round(time.perf_counter() - t0, 3),
        }
        stats.update(extra_stats or {})
        self.dataset_ = data
        self.featurized_ = featurized
        self.policy_ = LearnedPolicy(
            task=game.name,
            library=kept,
            particles=particles,
            weights=weights,
            demonstrations=[d.instance_id for d in demos],
            seed=self.seed,
            settings={**self.settings(), "dataset": data.settings},
            stats=stats,
        )
        return self
