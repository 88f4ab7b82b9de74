"""Acting with a particle posterior: posterior-weighted admissibility and argmax (Appendix A.5)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from twolip.policy.dnf import DNF, RuleSet
from twolip.settings_checks import check_choice

FloatArray = npt.NDArray[np.float64]


ACT_MODES = ("admissibility", "normalized")
TIE_MODES = ("random", "first")
"""How :meth:`MixturePolicy.choose` breaks exact ties: uniformly at random, or the first cell in
row-major order (the reference LPP code's ``np.argmax``, which also clicks (0, 0) where no
particle allows anything)."""


def check_ties(ties: str) -> str:
    """``ties`` if it is one of :data:`TIE_MODES`; else :class:`InvalidSettingsError`."""
    return check_choice("ties", ties, TIE_MODES)


class MixturePolicy:
    """``S_q(s, a) = sum_k w_k h_k(x(s, a))`` over every cell, then a random argmax.

    With ``use_map`` only the highest-weight particle (the first one on a tie) acts, with
    weight 1: the MAP ablation of Section 4.6. With ``act="normalized"`` each particle spreads
    its weight evenly over the cells it allows (``w_k h_k / |A_k|``, the reference code's
    policy): the probability that a click drawn from the posterior's policy is this cell, so a
    particle that allows many cells counts for less on each.
    """

    def __init__(
        self,
        particles: Sequence[DNF],
        weights: np.ndarray,
        *,
        use_map: bool = False,
        act: str = "admissibility",
        ties: str = "random",
    ) -> None:
        self.act_mode = check_choice("act", act, ACT_MODES)
        self.ties = check_ties(ties)
        w = np.asarray(weights, dtype=np.float64)
        if len(particles) == 0:
            raise ValueError("a mixture policy needs at least one particle")
        if w.shape != (len(particles),):
            raise ValueError(f"need one weight per particle ({len(particles)}), got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise ValueError("particle weights must be finite, non-negative and not all zero")
        self.particles: list[DNF] = list(particles)
        self.weights: FloatArray = w / w.sum()
        self.use_map = use_map
        top = int(np.argmax(self.weights))
        if use_map:
            self._active: list[tuple[DNF, float]] = [(self.particles[top], 1.0)]
        else:
            # A particle whose weight underflowed to 0 cannot change any score.
            self._active = [
                (p, float(wk)) for p, wk in zip(self.particles, self.weights, strict=True) if wk > 0
            ]
        self._map = self.particles[top]
        self._rules = RuleSet([p for p, _ in self._active])

    @property
    def map_particle(self) -> DNF:
        return self._map

    @property
    def features(self) -> tuple[int, ...]:
        """Features the scores read: those of particles with weight > 0 (the MAP's with use_map)."""
        return tuple(sorted({j for p, _ in self._active for j in p.features}))

    def scores(self, F: np.ndarray) -> FloatArray:
        """Admissibility of every cell from one state's feature masks ``F`` ``(m, H, W)``.

        Rows of ``F`` for features no active particle reads are never looked at. Particles are
        accumulated one at a time in a fixed order, so cells allowed by the same particles get
        bit-identical scores and tie exactly in :meth:`choose`.
        """
        F = np.asarray(F)
        if F.ndim != 3:
            raise ValueError(f"feature masks must have shape (m, H, W), got {F.shape}")
        cells = F.reshape(F.shape[0], F.shape[1] * F.shape[2])
        H = self._rules.evaluate_feature_major(cells)
        out = np.zeros(H.shape[1], dtype=np.float64)
        normalized = self.act_mode == "normalized"
        for (_, wk), allowed in zip(self._active, H, strict=True):
            if normalized:
                out += (wk / max(1, int(allowed.sum()))) * allowed
            else:
                out += wk * allowed
        return out.reshape(F.shape[1:])

    def choose(self, scores: np.ndarray, rng: np.random.Generator) -> tuple[int, int]:
        """A cell of maximum score, uniformly at random among exact ties (with ``ties="first"``:
        the first of them in row-major order).

        Exactly one ``rng.integers`` draw is made per call, with or without a tie and in either
        tie mode, so the generator advances the same way whatever the choice. When every score
        is 0 (no particle allows anything) every cell ties: the choice is uniform over the grid,
        or cell (0, 0) with ``ties="first"``.
        """
        s = np.asarray(scores, dtype=np.float64)
        if s.ndim != 2 or s.size == 0:
            raise ValueError(f"scores must be a non-empty (H, W) array, got shape {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError("scores must be finite")
        best = np.flatnonzero(s == s.max())
        drawn = int(rng.integers(len(best)))
        flat = int(best[0 if self.ties == "first" else drawn])
        r, c = divmod(flat, s.shape[1])
        return r, c

    def act(self, F: np.ndarray, rng: np.random.Generator) -> tuple[int, int]:
        """``choose(scores(F), rng)``."""
        return self.choose(self.scores(F), rng)

    def explain(self, names: Sequence[str], top: int = 5) -> str:
        """The MAP rule and the ``top`` heaviest particles with their weights, as readable logic."""
        order = sorted(range(len(self.particles)), key=lambda k: (-self.weights[k], k))
        shown = order[: max(top, 0)]
        K = len(self.particles)
        plural = "s" if K != 1 else ""
        if self.use_map:
            head = f"MAP rule alone (of {K} particle{plural})"
        else:
            head = f"posterior mixture of {K} particle{plural}"
        lines = [
            f"policy: {head}",
            f"MAP rule: {self._map.to_str(names)}",
            f"top {len(shown)} of {K} particle{plural}:",
        ]
        for rank, k in enumerate(shown, start=1):
            lines.append(f"  {rank}. w={self.weights[k]:.4f}  {self.particles[k].to_str(names)}")
        return "\n".join(lines)


def with_backoff(
    particles: list[DNF],
    weights: npt.NDArray[np.float64],
    backup: list[DNF],
    backup_weights: npt.NDArray[np.float64],
    share: float,
) -> tuple[list[DNF], npt.NDArray[np.float64]]:
    """One mixture of a posterior and a backup posterior that carries ``share`` of the weight:
    with a tiny share the backup decides only where the posterior admits no cell at all (and
    breaks the posterior's exact ties)."""
    merged: dict[DNF, float] = {}
    for rule, wk in zip(particles, weights, strict=True):
        merged[rule] = merged.get(rule, 0.0) + (1.0 - share) * float(wk)
    for rule, wk in zip(backup, backup_weights, strict=True):
        merged[rule] = merged.get(rule, 0.0) + share * float(wk)
    return list(merged), np.array(list(merged.values()), dtype=np.float64)
