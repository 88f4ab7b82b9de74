"""The Python front door: ``twolip.learn`` gives a :class:`Policy` you can act with, evaluate,
read, report and save, without assembling settings, proposers and learners by hand.

    >>> import twolip
    >>> policy = twolip.learn("StopTheFall", demos=[0, 1, 2])
    >>> print(policy.rule)
    >>> policy.evaluate("test").rate

Everything here is a thin layer over :func:`twolip.pipeline.learn_policy` and
:class:`twolip.policy.learned.LearnedPolicy`, so a policy learned here is the model
``twolip learn`` writes for the same task, demonstrations, method and seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from twolip.errors import InvalidSettingsError

if TYPE_CHECKING:
    import gymnasium

    from twolip.data import Demonstration
    from twolip.evaluation import EvaluationReport
    from twolip.features.library import FeatureLibrary
    from twolip.games import Action
    from twolip.llm.client import LLMClient
    from twolip.llm.config import LLMConfig
    from twolip.pipeline import LearnSettings
    from twolip.policy.learned import LearnedPolicy

Method = Literal["guided", "dsl", "lpp", "llm"]
METHODS: tuple[str, ...] = ("guided", "dsl", "lpp", "llm")
"""What writes the features, as ``twolip learn --proposer`` names it: the offline guided
search (the default), the oracle grammar's first programs, the LPP baseline, or an LLM."""

Demos = int | Sequence[int] | Sequence["Demonstration"] | str | Path


class Policy:
    """A learned policy: ``str(policy)`` and :attr:`rule` are its MAP rule in readable names."""

    def __init__(self, learned: LearnedPolicy) -> None:
        self.learned = learned
        """The underlying model (:class:`twolip.policy.learned.LearnedPolicy`)."""

    @property
    def task(self) -> str:
        return self.learned.task

    @property
    def rule(self) -> str:
        """The maximum-a-posteriori rule, one clause per line."""
        return self.learned.rule

    def __str__(self) -> str:
        return self.rule

    def __repr__(self) -> str:
        return (
            f"Policy(task={self.task!r}, demonstrations={self.learned.demonstrations}, "
            f"features={len(self.learned.library)})"
        )

    def act(self, grid: Any, seed: int = 0) -> Action:
        """The cell to click in ``grid`` (tokens or codes); ties broken by ``seed``."""
        return self.learned.act(self._codes(grid), np.random.default_rng(seed))

    def evaluate(
        self,
        split: Literal["train", "test"] | int = "test",
        *,
        seed: int | None = None,
        horizon: int | None = None,
    ) -> EvaluationReport:
        """Success on the canonical ``"train"`` (0-9) or ``"test"`` (10-19) instances, or on
        that many freshly generated ones (the same layouts ``twolip run`` draws)."""
        from twolip.games import get_game
        from twolip.splits import canonical_split, generated_split

        game = get_game(self.task)
        if isinstance(split, str):
            chosen = canonical_split(game, split)
        elif isinstance(split, int) and not isinstance(split, bool) and split >= 1:
            chosen = generated_split(game, split)
        else:
            raise InvalidSettingsError(
                f"split must be 'train', 'test' or a positive number of generated instances, "
                f"got {split!r}"
            )
        return self._evaluate(chosen.codes, chosen.ids, chosen.label, seed, horizon)

    def evaluate_on(
        self, grids: Sequence[Any], *, seed: int | None = None, horizon: int | None = None
    ) -> EvaluationReport:
        """Success on instances of your own (grids of tokens or codes), numbered 0..n-1."""
        codes = [self._codes(grid) for grid in grids]
        return self._evaluate(codes, list(range(len(codes))), "given", seed, horizon)

    def _codes(self, grid: Any) -> Any:
        from twolip.games import get_game

        array = np.asarray(grid)
        return array if array.dtype.kind in "iu" else get_game(self.task).encode(array)

    def _evaluate(
        self,
        codes: Sequence[Any],
        ids: Sequence[int],
        label: str,
        seed: int | None,
        horizon: int | None,
    ) -> EvaluationReport:
        from twolip.evaluation import evaluate
        from twolip.games import get_game

        try:
            return evaluate(
                get_game(self.task),
                self.learned.act,
                codes,
                ids,
                split=label,
                seed=self.learned.seed if seed is None else seed,
                horizon=horizon,
                abstains=self.learned.abstains,
                failures=self.learned.feature_failures,
            )
        finally:
            self.learned.close()

    def report(self, path: str | Path, *, generated: int = 100) -> Path:
        """Write the HTML report ``twolip report`` writes (evaluating on the canonical splits
        and ``generated`` fresh layouts); returns its path."""
        from twolip.experiments.main_job import report_saved_policy

        out = Path(path)
        report_saved_policy(self.learned, out, generated=generated)
        return out

    def save(self, path: str | Path) -> Path:
        """Write the model file (``twolip show``, ``evaluate`` and ``report`` read it)."""
        out = Path(path)
        self.learned.save(out)
        return out

    @classmethod
    def load(cls, path: str | Path) -> Policy:
        """Read a model file written by :meth:`save` or ``twolip learn``."""
        from twolip.policy.learned import LearnedPolicy

        return cls(LearnedPolicy.load(path))


def learn(
    task: str,
    demos: Demos = 3,
    *,
    method: Method = "guided",
    seed: int = 0,
    settings: LearnSettings | None = None,
    features: FeatureLibrary | None = None,
    llm: LLMConfig | None = None,
) -> Policy:
    """Learn ``task`` from demonstrations and return the policy.

    ``demos`` is a number of the canonical training instances 0-9 to draw (with ``seed``, as
    ``twolip learn --num-demos``), a list of their ids, recorded demonstrations (an episode
    file's path, or a list such as :func:`twolip.episodes.load_episodes` returns), any of
    them played or recorded on a game registered with :func:`twolip.games.register`.
    ``method`` names what writes the features (:data:`METHODS`); ``llm`` configures the
    endpoint when it is ``"llm"``. ``settings`` overrides every learning setting (its
    proposer must agree with ``method``); ``features`` starts from a given library.
    """
    from twolip.games import resolve_task
    from twolip.pipeline import learn_policy

    game_name = resolve_task(task)
    settings = _settings(method, game_name, seed, settings)
    demo_ids, given = _demonstrations(game_name, demos, seed)
    if method == "llm" and llm is None:
        raise InvalidSettingsError(
            "method 'llm' needs an endpoint: pass llm=twolip.llm.config.LLMConfig(model=..., "
            "base_url=...)"
        )
    client = None
    if method == "llm" and llm is not None:
        from twolip.llm.client import LLMClient

        client = LLMClient(llm)
    try:
        proposer = _llm_proposer(client, game_name, demo_ids, given, seed) if client else None
        result = learn_policy(
            game_name,
            demo_ids if given is None else None,
            settings,
            demonstrations=given,
            library=features,
            proposer=proposer,
        )
    finally:
        if client is not None:
            client.close()
    if client is not None:
        result.policy.stats["llm_usage"] = client.usage.to_json()
    return Policy(result.policy)


def make_env(task: str, **kwargs: Any) -> gymnasium.Env[Any, Any]:
    """The gymnasium environment of ``task`` (``instance=`` or ``grid=``, ``render_mode=``), the
    same as ``gymnasium.make("twolip/<Task>-v0", ...)`` for a registered game."""
    import gymnasium

    from twolip.games import env_id, register_envs, resolve_task

    register_envs()  # registered already when gymnasium's import ran the hook; cheap again
    return gymnasium.make(env_id(resolve_task(task)), **kwargs)


def _settings(method: str, task: str, seed: int, settings: LearnSettings | None) -> LearnSettings:
    from twolip.learner import PolicyLearner
    from twolip.pipeline import LearnSettings

    if method not in METHODS:
        raise InvalidSettingsError(
            f"unknown method {method!r}: expected one of {', '.join(METHODS)}"
        )
    if method == "lpp":
        if settings is not None:
            raise InvalidSettingsError("method 'lpp' fixes its own settings; leave settings out")
        from twolip.baselines.lpp import lpp_programs, lpp_settings

        return lpp_settings(seed, lpp_programs(task))
    if settings is None:
        return LearnSettings(proposer=method, learner=PolicyLearner(seed=seed))  # type: ignore[arg-type]
    if settings.proposer != method:
        raise InvalidSettingsError(
            f"settings.proposer is {settings.proposer!r} but method is {method!r}"
        )
    return replace(settings, learner=replace(settings.learner, seed=seed))


def _demonstrations(
    task: str, demos: Demos, seed: int
) -> tuple[list[int], list[Demonstration] | None]:
    from twolip.data import Demonstration, choose_demonstrations
    from twolip.episodes import load_episodes

    if isinstance(demos, str | Path):
        episodes = load_episodes(demos, task)
        return episodes.ids, list(episodes)
    if isinstance(demos, bool):
        raise InvalidSettingsError(f"demos must be a count, ids or demonstrations, got {demos!r}")
    if isinstance(demos, int):
        return choose_demonstrations(demos, seed), None
    items: list[Any] = list(demos)
    if not items:
        raise InvalidSettingsError("demos is empty: give a count, ids or demonstrations")
    if all(isinstance(d, Demonstration) for d in items):
        return [d.instance_id for d in items], items
    if all(isinstance(d, int) and not isinstance(d, bool) for d in items):
        return [int(d) for d in items], None
    raise InvalidSettingsError(
        "demos must be a count, a list of instance ids, recorded demonstrations or an episode "
        f"file, got a list of {sorted({type(d).__name__ for d in items})}"
    )


def _llm_proposer(
    client: LLMClient,
    task: str,
    demo_ids: list[int],
    given: list[Demonstration] | None,
    seed: int,
) -> Any:
    from twolip.data import collect_demonstrations
    from twolip.games import get_game
    from twolip.induction.llm_proposer import LLMProposer

    demos = given or collect_demonstrations(get_game(task), demo_ids)
    return LLMProposer(client, demos, transcript_dir=None, seed=seed)
