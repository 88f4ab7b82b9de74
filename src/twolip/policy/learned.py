"""A learned TwoLIP policy: the feature library, the posterior's particles and weights.

``str(policy)`` is the MAP rule; :meth:`LearnedPolicy.explain` shows the top particles with each
feature's source. It saves to readable, diffable JSON (no pickle) and loads back exactly,
including whether it acts by the MAP particle alone (:meth:`LearnedPolicy.with_map`).
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip import __version__, safe_io
from twolip.errors import FeatureFileError, ModelFileError
from twolip.features.engine import FeatureEngine, with_prior
from twolip.features.library import FeatureLibrary
from twolip.features.readable import readable_names
from twolip.games import Action, CodeGrid, get_game
from twolip.policy.dnf import DNF
from twolip.policy.mixture import MixturePolicy

FORMAT = "twolip-policy"
FORMAT_VERSION = 1
"""The model file's format and version (checked on load by :mod:`twolip.policy.model_schema`)."""
SCORE_CACHE_SIZE = 4096


@dataclass
class LearnedPolicy:
    """What ``twolip learn`` produces. Particles index into ``library``."""

    task: str
    library: FeatureLibrary
    particles: list[DNF]
    weights: npt.NDArray[np.float64]
    demonstrations: list[int]
    """The canonical instances the expert demonstrated, or the ids of :attr:`episodes`."""
    seed: int
    settings: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    use_map: bool = False
    episodes: dict[str, Any] | None = None
    """The recorded episodes the policy was learned from, when they were given rather than
    played by the expert on canonical instances: ``{"source": file name or None, "sha256":
    the file's or None, "episodes": [episode records as the file holds them]}``."""
    _engine: FeatureEngine | None = field(default=None, repr=False, compare=False)
    _mixture: MixturePolicy | None = field(default=None, repr=False, compare=False)
    _score_cache: dict[tuple[tuple[int, ...], bytes], npt.NDArray[np.float64]] = field(
        default_factory=dict, repr=False, compare=False
    )

    # ------------------------------------------------------------------ acting
    def _ready(self) -> tuple[FeatureEngine, MixturePolicy]:
        if self._engine is None or self._mixture is None:
            used = sorted({i for p in self.particles for i in p.features})
            local = {g: k for k, g in enumerate(used)}
            mapping = [local.get(i, -1) for i in range(len(self.library))]
            remapped = [p.remap(mapping) for p in self.particles]
            self._engine = FeatureEngine(get_game(self.task), self.library.subset(used))
            self._mixture = MixturePolicy(
                remapped,
                self.weights,
                use_map=self.use_map,
                act=str(self.settings.get("act", "admissibility")),
                ties=str(self.settings.get("ties", "random")),
            )
        return self._engine, self._mixture

    def scores(self, codes: CodeGrid) -> npt.NDArray[np.float64]:
        """S_q(s, a) for every cell (posterior expected admissibility, or the MAP's 0/1).

        Scores are a pure function of the state, so a state seen again (a policy stuck
        clicking a no-op cell) is answered from a small cache.
        """
        key = (codes.shape, codes.tobytes())
        hit = self._score_cache.get(key)
        if hit is None:
            engine, mixture = self._ready()
            hit = mixture.scores(engine.masks(codes))
            hit.flags.writeable = False
            if len(self._score_cache) >= SCORE_CACHE_SIZE:
                self._score_cache.pop(next(iter(self._score_cache)))
            self._score_cache[key] = hit
        return hit

    def abstains(self, codes: CodeGrid) -> bool:
        """True when no particle (with weight) admits any cell of the state."""
        return not bool(self.scores(codes).any())

    def act(self, codes: CodeGrid, rng: np.random.Generator) -> Action:
        """argmax_a S_q(s, a); ties (including no cell above zero) broken uniformly by ``rng``."""
        _, mixture = self._ready()
        return mixture.choose(self.scores(codes), rng)

    def feature_failures(self) -> tuple[int, str | None]:
        """How many source-feature evaluations failed or timed out while acting so far (each
        counted as False), and the first such failure."""
        if self._engine is None:
            return 0, None
        return self._engine.failures, self._engine.first_failure

    def with_map(self, use_map: bool = True) -> LearnedPolicy:
        """The same posterior acting by its MAP particle alone (the ablation of Figure 4b)."""
        return LearnedPolicy(
            task=self.task,
            library=self.library,
            particles=self.particles,
            weights=self.weights,
            demonstrations=self.demonstrations,
            seed=self.seed,
            settings=self.settings,
            stats=self.stats,
            use_map=use_map,
        )

    def close(self) -> None:
        if self._engine is not None:
            self._engine.close()
        self._engine = None
        self._mixture = None
        self._score_cache.clear()

    # ------------------------------------------------------------------ reading
    @property
    def map_particle(self) -> DNF:
        return self.particles[int(np.argmax(self.weights))]

    def feature_names(self) -> list[str]:
        """Readable, unique names (a DSL program's short form, a source feature's own name)."""
        return readable_names(self.library, get_game(self.task).tokens)

    def __str__(self) -> str:
        return self.map_particle.to_str(self.feature_names())

    @property
    def rule(self) -> str:
        """The MAP rule in readable names, one clause per line (what ``twolip learn`` prints
        and the report shows)."""
        return self.map_particle.to_str(self.feature_names(), one_clause_per_line=True)

    def explain(self, top: int = 5) -> str:
        """The MAP rule, the top particles with their weights, and the features they use."""
        names = self.feature_names()
        lines = [
            f"{self.task} policy learned from demonstrations {self.demonstrations} (seed {self.seed})"
        ]
        lines.append(f"MAP rule: {self.map_particle.to_str(names)}")
        order = np.argsort(-self.weights, kind="stable")[: max(top, 0)]
        lines.append(f"top {len(order)} of {len(self.particles)} particles:")
        for rank, k in enumerate(order, 1):
            lines.append(f"  {rank}. w={self.weights[k]:.3f}  {self.particles[k].to_str(names)}")
        used = sorted({i for k in order for i in self.particles[k].features})
        lines.append("features:")
        for i in used:
            f = self.library[i]
            lines.append(
                f"  {names[i]}  ({f.id}, {f.kind}, {f.origin}, log prior {f.log_prior:.2f})"
            )
            if f.kind == "dsl" or f.name != names[i]:
                lines.append(f"      {f.name}")
            if f.description:
                lines.append(f"      {f.description}")
            if f.kind == "source":
                lines.extend("      " + line for line in f.source.rstrip().splitlines())
        return "\n".join(lines)

    # ------------------------------------------------------------------ persistence
    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "task": self.task,
            "features": self.library.to_json()["features"],
            "particles": [p.to_json() for p in self.particles],
            "weights": [float(w) for w in self.weights],
            "demonstrations": list(self.demonstrations),
            "seed": self.seed,
            "settings": self.settings,
            "stats": without_timings(self.stats),
            **({"use_map": True} if self.use_map else {}),  # absent: the whole mixture acts
            **({"episodes": self.episodes} if self.episodes is not None else {}),
            "versions": _versions(),
        }

    def to_text(self) -> str:
        """The model file's text. Strict JSON: a non-finite number (a NaN statistic, a -inf
        prior) is written as null, so every saved model loads again (the loader refuses NaN and
        Infinity). Timings are left out (:func:`without_timings`): one setting and seed, one
        text, byte for byte."""
        data = self.to_json()
        try:
            return _one_key_per_line(data)
        except ValueError:  # a non-finite number: the walk that nulls them is needed after all
            return _one_key_per_line(safe_io.finite(data))

    def fingerprint(self) -> str:
        """The SHA-256 of the model file's bytes: the same for every model learned with the
        same settings and seed (and for the file loaded back)."""
        import hashlib

        return hashlib.sha256(self.to_text().encode("utf-8")).hexdigest()

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_text` to ``path``."""
        safe_io.write_text(path, self.to_text(), "model")

    @classmethod
    def from_json(cls, data: Any, where: str = "model") -> LearnedPolicy:
        from twolip.policy.model_schema import check_model  # pydantic: only to read a model

        check_model(data, where)  # every field, so nothing below meets a surprise
        try:
            task = data["task"]
            game = get_game(task)
            library = FeatureLibrary.from_json({"features": data["features"]}, where)
            library = FeatureLibrary([with_prior(f, game) for f in library])  # null: as learned
            particles = [DNF.from_json(p) for p in data["particles"]]
            weights = np.asarray(data["weights"], dtype=np.float64)
            demos = [int(i) for i in data["demonstrations"]]
            seed = int(data["seed"])
        except (KeyError, TypeError, ValueError, FeatureFileError) as exc:
            raise ModelFileError(f"{where}: malformed policy file ({exc})") from None
        if len(weights) != len(particles) or not particles:
            raise ModelFileError(f"{where}: {len(particles)} particles but {len(weights)} weights")
        for p in particles:
            if any(i >= len(library) for i in p.features):
                raise ModelFileError(f"{where}: a particle uses a feature index beyond the library")
        return cls(
            task=task,
            library=library,
            particles=particles,
            weights=weights,
            demonstrations=demos,
            seed=seed,
            settings=dict(data.get("settings") or {}),
            stats=dict(data.get("stats") or {}),
            use_map=bool(data.get("use_map", False)),
            episodes=data.get("episodes"),
        )

    @classmethod
    def load(cls, path: str | Path) -> LearnedPolicy:
        data = safe_io.load(path, ModelFileError, "model file")
        return cls.from_json(data, str(path))


TIMING_KEYS = frozenset({"learn_seconds", "seconds"})
"""Wall-clock fields of a learning run's statistics (the run's, each round's, each strategy
trial's): they stay in memory and in the log, never in the model file."""


def without_timings(value: Any) -> Any:
    """``value`` (a model's statistics) without its wall-clock fields, at any depth, so the
    same settings and seed always write the same bytes (a model is known by its hash)."""
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def _one_key_per_line(data: dict[str, Any]) -> str:
    """JSON with one top-level key per line, each value compact: written by json's C encoder
    (an indented dump takes its pure-Python path, several times slower on a large model)."""
    lines = (f" {json.dumps(k)}: {json.dumps(v, allow_nan=False)}" for k, v in data.items())
    return "{\n" + ",\n".join(lines) + "\n}\n"


def _versions() -> dict[str, str]:
    from importlib.metadata import version  # the installed versions, without importing them

    return {
        "twolip": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scikit-learn": version("scikit-learn"),
        "gymnasium": version("gymnasium"),
    }
