"""Arms for ``evaluate_arms.py`` that change how twolip's trees break ties between equally good
splits (``"trees.ties"``), beside the product's own choice
(:func:`twolip.policy.cart.break_ties`: each seed takes the least hash of the seed, the node and
the column).

The question: a tie between splits is usually two columns that agree on the node's rows, one
of them simpler by the prior (columns come best prior first). Taking the simpler one names the
rule in the terms the prior prefers; drawing at random across seeds offers the posterior more
varied candidates. The arms: ``"prior"``, every seed takes the best-prior column (so the seeds
grow the same tree), and ``"prior-first"``, seed 0 does (it is also the seed of the guided
proposer's screening posteriors) and the other seeds draw as the product does.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

import twolip.policy.cart as cart

MODES = ("prior", "prior-first")
_PLAIN = cart.break_ties


def install(mode: str | None) -> None:
    """Make twolip's trees break ties by ``mode`` (None: as the product does)."""
    if mode is None:
        cart.break_ties = _PLAIN
        return
    if mode not in MODES:
        raise ValueError(f"trees.ties must be one of {MODES}, got {mode!r}")

    def break_ties(
        seeds: Sequence[int],
        node_key: int,
        tied: npt.NDArray[np.intp],
        seed_hash: dict[int, np.uint64],
        column_hash: npt.NDArray[np.uint64],
    ) -> list[int]:
        drawn = _PLAIN(seeds, node_key, tied, seed_hash, column_hash)
        best = int(tied.min())
        return [best if mode == "prior" or s == 0 else c for s, c in zip(seeds, drawn, strict=True)]

    cart.break_ties = break_ties
