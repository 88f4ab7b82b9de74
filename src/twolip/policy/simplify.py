"""Shorter rules by local search: the simple rule a tree does not propose.

A decision tree grows until its leaves are pure, so its rule carries literals that only isolate
a few noisy or colliding examples. Deleting one literal (a clause says less) or one clause (the
rule allows less) gives a neighbour; greedily taking the best-scoring neighbour while the
posterior objective (likelihood plus prior) rises ends at a rule no single deletion improves.
The search only ever proposes candidates: the posterior still scores and ranks them with all the
others.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from twolip.policy.dnf import DNF

Score = Callable[[list[DNF]], npt.NDArray[np.float64]]
"""Log posterior (up to a constant) of each rule."""


def deletions(rule: DNF) -> list[DNF]:
    """Every distinct rule one clause or one literal shorter than ``rule``."""
    out: dict[DNF, None] = {}
    clauses = rule.clauses
    for i, clause in enumerate(clauses):
        rest = clauses[:i] + clauses[i + 1 :]
        out.setdefault(DNF(rest), None)
        for j in range(len(clause)):
            shorter = clause[:j] + clause[j + 1 :]
            out.setdefault(DNF((*rest, shorter)), None)
    out.pop(rule, None)
    return list(out)


def simplify(rules: Sequence[DNF], score: Score, *, max_steps: int = 200) -> list[DNF]:
    """Each rule after greedy best-deletion ascent on ``score`` (at most ``max_steps`` steps).

    Ties between neighbours go to the first in :func:`deletions` order, so the search is
    deterministic. Returns one rule per input rule (the rule itself when nothing improves it).
    """
    out = []
    for rule in rules:
        current = rule
        best = float(score([rule])[0])
        for _ in range(max_steps):
            options = deletions(current)
            if not options:
                break
            values = score(options)
            k = int(np.argmax(values))
            if not values[k] > best + 1e-9 * (1.0 + abs(best)):
                break
            current, best = options[k], float(values[k])
        out.append(current)
    return out
