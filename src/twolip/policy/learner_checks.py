"""What :class:`twolip.learner.PolicyLearner` accepts, checked field by field before it learns.

The learner is a plain dataclass (scikit-learn style: the constructor only stores), so a bad
value would otherwise surface deep in numpy or scikit-learn, or worse, learn a policy that
cannot act or be loaded back (a backoff of 2 gives negative particle weights).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twolip.bounds import MAX_SEED
from twolip.bounds import check as check_bound
from twolip.errors import InvalidSettingsError
from twolip.policy.mixture import ACT_MODES, TIE_MODES
from twolip.policy.posterior import LIKELIHOODS
from twolip.policy.trees import BALANCE_MODES, TREE_LEARNERS
from twolip.settings_checks import (
    check_choice,
    check_flag,
    check_integer,
    check_integers,
    check_number,
    check_optional_integer,
)


def check_learner_settings(learner: Any) -> None:
    """Raise :class:`twolip.errors.InvalidSettingsError` for the first field of ``learner``
    outside what it accepts; the message names the field, the accepted values and the value."""
    check_bound("particles", learner.num_particles, "num_particles")
    for name in ("eps_fn", "eps_fp"):
        check_number(name, getattr(learner, name), 0.0, 0.5, low_open=True)
    for name in ("alpha", "feature_prior_weight", "beta"):
        check_number(name, getattr(learner, name), 0.0)
    check_choice("likelihood", learner.likelihood, LIKELIHOODS)
    check_choice("act", learner.act, ACT_MODES)
    check_choice("ties", learner.ties, TIE_MODES)
    check_choice("balance", learner.balance, BALANCE_MODES)
    check_choice("tree_learner", learner.tree_learner, TREE_LEARNERS)
    check_flag("require_consistent", learner.require_consistent)
    check_flag("token_trees", learner.token_trees)
    check_integers("tree_seeds", learner.tree_seeds, 0, maximum=MAX_SEED)
    if learner.prefix_sizes is not None:
        check_integers("prefix_sizes", learner.prefix_sizes, 1, meaning=", or None")
    check_optional_integer("prefix_step", learner.prefix_step, 1, " (None: Fibonacci prefixes)")
    check_optional_integer("max_depth", learner.max_depth, 1, " (None: unlimited)")
    check_integer("cut_depth", learner.cut_depth, 0, meaning=" (0: whole trees only)")
    for name in ("simplify", "compress", "compress_split"):
        check_integer(name, getattr(learner, name), 0, meaning=" (how many; 0: off)")
    check_number("compress_tolerance", learner.compress_tolerance, 0.0, 1.0)  # as compress_rules
    check_number(
        "backoff", learner.backoff, 0.0, 1.0, meaning=" (the backup posterior's share; 0: none)"
    )
    check_bound("seed", learner.seed)


def check_fit_inputs(game: Any, demos: Any, data: Any, featurized: Any) -> None:
    """Refuse a dataset, featurization and game that do not belong together (one of them
    rebuilt or swapped), before they meet deep in the posterior's arithmetic."""
    n = featurized.X.shape[0]
    shapes = {"labels": data.y.shape, "weights": data.w.shape, "state indices": data.state_of.shape}
    if any(shape != (n,) for shape in shapes.values()):
        got = ", ".join(f"{shape} {name}" for name, shape in shapes.items())
        raise InvalidSettingsError(
            f"the featurized matrix has {n} rows but the dataset has {got}; featurize the "
            "dataset you fit on (twolip.features.featurize.featurize(game, data, library))"
        )
    w = np.asarray(data.w, dtype=np.float64)
    if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise InvalidSettingsError(
            "example weights must be finite, non-negative and not all zero; got "
            f"{int(np.sum(~np.isfinite(w)))} not finite and {int(np.sum(w < 0))} negative "
            f"of {len(w)}; rebuild the dataset (twolip.data.DatasetSettings.build)"
        )
    for demo in demos:
        if not demo.states:  # nothing to check (and nothing it adds to the dataset)
            continue
        codes = np.asarray(demo.states[0])
        codes_ok = codes.ndim == 2 and codes.size and 0 <= codes.min() <= codes.max()
        problems = (
            game.check_pieces(codes)
            if codes_ok and codes.max() < len(game.tokens)
            else [f"codes outside 0..{len(game.tokens) - 1}"]
        )
        if problems:
            raise InvalidSettingsError(
                f"the demonstration of instance {demo.instance_id} is not a {game.name} state "
                f"({'; '.join(problems)}); pass the game the demonstrations were collected on"
            )
