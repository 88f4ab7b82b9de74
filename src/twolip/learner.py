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
from twolip.features.collisions import bucket_ids
from twolip.features.featurize import Featurized
from twolip.games import Game
from twolip.policy.learned import LearnedPolicy
from twolip.policy.posterior import Posterior, PosteriorSettings, infer_posterior
from twolip.policy.trees import propose_particles

log = logging.getLogger(__name__)

Progress = Callable[[str], None]


def aggregate_rows(
    X: npt.NDArray[np.bool_], y: npt.NDArray[np.bool_], w: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """Merge examples with the same feature vector and label, summing their weights.

    Trees, likelihoods and priors only see (x, y, weight), so the merged data give the same
    posterior; on all-cells datasets it is often ten times smaller.
    """
    ids, _ = bucket_ids(np.concatenate([X, y[:, None]], axis=1))
    _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    weights = np.bincount(inverse.ravel(), weights=w).astype(np.float64)
    return X[first], y[first], weights


@dataclass
class PolicyLearner:
    """Bayesian inference over DNF policies of a feature library (paper Section 3.3, App. A)."""

    num_particles: int = 25
    eps_fn: float = 1e-4
    """Rejecting the expert's click is the costly mistake (A.2); chosen on generated
    instances by scripts/tune_posterior.py, never on the canonical test split."""
    eps_fp: float = 0.01
    alpha: float = 1.0
    feature_prior_weight: float = 1.0
    tree_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    prefix_sizes: tuple[int, ...] | None = None
    max_depth: int | None = None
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
            "tree_seeds": list(self.tree_seeds),
            "prefix_sizes": None if self.prefix_sizes is None else list(self.prefix_sizes),
            "max_depth": self.max_depth,
            "seed": self.seed,
        }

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
    ) -> tuple[Posterior, int]:
        """The posterior over rules of the columns of ``X`` (and how many candidates were
        scored): tree particles on prefixes in prior order, kept by the soft likelihood and the
        prior. ``fit`` and the guided proposer's screening and validation all use this."""
        say = progress or log.debug
        order = np.argsort(-log_priors, kind="stable")
        Xa, ya, wa = aggregate_rows(X, y, w)
        say(f"rows: {len(y)} examples, {len(ya)} distinct (feature vector, label) rows")
        candidates = propose_particles(
            Xa,
            ya,
            wa,
            order.tolist(),
            prefix_sizes=self.prefix_sizes,
            seeds=self.tree_seeds,
            max_depth=self.max_depth,
        )
        say(f"particles: {len(candidates)} distinct candidate policies")
        posterior = infer_posterior(
            candidates,
            Xa,
            ya,
            wa,
            log_priors,
            PosteriorSettings(
                eps_fn=self.eps_fn,
                eps_fp=self.eps_fp,
                alpha=self.alpha,
                num_particles=self.num_particles,
                feature_prior_weight=self.feature_prior_weight,
            ),
        )
        return posterior, len(candidates)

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
        say = progress or log.debug
        t0 = time.perf_counter()
        kept = featurized.library
        say(
            f"features: {len(kept)} kept of {len(featurized.verdicts)}; "
            f"R* = {featurized.collisions.r_star:.4f}, {featurized.collisions.n_mixed} mixed buckets"
        )
        if len(kept) == 0:
            raise NoFeaturesError(
                "no feature survived filtering: every feature was constant, duplicated or failed "
                "on the demonstrations; see the verdicts"
            )
        log_priors = np.array([f.log_prior for f in kept], dtype=np.float64)
        posterior, num_candidates = self.infer(featurized.X, data.y, data.w, log_priors, say)
        stats: dict[str, Any] = {
            "examples": len(data),
            "positives": data.num_positive,
            "states": len(data.states),
            "equivalent_dropped": data.equivalent_dropped,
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
            particles=list(posterior.particles),
            weights=np.asarray(posterior.weights, dtype=np.float64),
            demonstrations=[d.instance_id for d in demos],
            seed=self.seed,
            settings={**self.settings(), "dataset": data.settings},
            stats=stats,
        )
        return self
