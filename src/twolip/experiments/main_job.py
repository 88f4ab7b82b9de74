"""``twolip run``: learn one task, evaluate it, print the rule and a table, write the report."""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twolip import safe_io
from twolip.bounds import check as check_bound
from twolip.data import Demonstration
from twolip.evaluation import EvaluationReport, evaluate
from twolip.features.library import FeatureLibrary
from twolip.games import Game, Rollout, get_game, rollout_codes
from twolip.induction.loop import Proposer
from twolip.pipeline import LearnResult, LearnSettings, learn_policy
from twolip.policy.learned import LearnedPolicy
from twolip.splits import GENERATED_SEED, evaluation_splits

log = logging.getLogger(__name__)

DEFAULT_GENERATED = 100


@dataclass
class MainJobResult:
    learned: LearnResult
    evaluations: list[EvaluationReport]
    out_dir: Path
    report_path: Path
    policy_path: Path

    def table(self) -> list[dict[str, Any]]:
        return result_rows(self.evaluations)


def result_rows(evaluations: Sequence[EvaluationReport]) -> list[dict[str, Any]]:
    """One row per split (its label, successes, total and rate): the printed table's and the
    report's."""
    return [
        {"split": e.split, "success": e.success, "total": e.total, "rate": round(e.rate, 3)}
        for e in evaluations
    ]


def default_out_dir(task: str) -> Path:
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{task}-{stamp}"


def run_main_job(
    task: str,
    demo_ids: Sequence[int] | None,
    settings: LearnSettings,
    *,
    seed: int,
    demonstrations: Sequence[Demonstration] | None = None,
    out_dir: Path,
    generated: int = DEFAULT_GENERATED,
    gen_seed: int = GENERATED_SEED,
    scale: tuple[float, float] | None = None,
    library: FeatureLibrary | None = None,
    proposer: Proposer | None = None,
    usage: Callable[[], dict[str, Any]] | None = None,
    progress: Callable[[str], None] | None = None,
    bar: Callable[[int, str], Any] | None = None,
) -> MainJobResult:
    """Learn, evaluate on the held-out canonical and generated instances (``scale``: their
    board size, as in :meth:`~twolip.games.Game.generate_codes`), save everything."""
    from twolip.experiments.report import write_report

    say = progress or log.info
    game = get_game(task)
    check_bound("generated", generated)
    if scale is not None and generated > 0:
        game.side_range(scale)  # a size the task cannot draw: refused before learning
    safe_io.ensure_dir(out_dir, "run output")  # before learning: fail in a second, not later
    learned = learn_policy(
        task,
        demo_ids,
        settings,
        demonstrations=demonstrations,
        library=library,
        proposer=proposer,
        progress=say,
    )
    policy = learned.policy
    if usage is not None:
        policy.stats["llm_usage"] = usage()
    evaluations = evaluate_splits(
        game, policy, seed=seed, generated=generated, gen_seed=gen_seed, scale=scale, bar=bar
    )
    demos = demonstration_rollouts(game, policy)
    result = MainJobResult(
        learned, evaluations, out_dir, out_dir / RUN_FILES[1], out_dir / RUN_FILES[0]
    )
    with safe_io.staged_outputs(out_dir, RUN_FILES, "run output") as staging:
        policy.save(staging / RUN_FILES[0])
        write_report(
            staging / RUN_FILES[1],
            title=f"twolip: {task} from {len(learned.demos)} demonstrations",
            game=game,
            policy=policy,
            demonstrations=demos,
            evaluations=evaluations,
            rounds=learned.induced.rounds if learned.induced else [],
            verdicts=learned.verdicts,
            settings={
                "task": task,
                "demonstrations": list(policy.demonstrations),
                "seed": seed,
                **settings.to_json(),
                **policy.settings,
            },
            usage=policy.stats.get("llm_usage"),
            results=result.table(),
        )
    return result


RUN_FILES = ("policy.json", "report.html")
"""What a run writes into its folder (besides LLM transcripts): both, or neither."""


def evaluate_splits(
    game: Game,
    policy: LearnedPolicy,
    *,
    seed: int,
    generated: int,
    gen_seed: int = GENERATED_SEED,
    scale: tuple[float, float] | None = None,
    bar: Callable[[int, str], Any] | None = None,
) -> list[EvaluationReport]:
    """The policy on the canonical training and test instances and ``generated`` fresh ones
    (the test episodes kept for the report's animations); closes the policy's workers."""
    evaluations = []
    try:
        for split in evaluation_splits(game, generated, gen_seed, scale):
            progress_bar = bar(len(split.ids), f"evaluating {split.label}") if bar else None
            evaluations.append(
                evaluate(
                    game,
                    policy.act,
                    split.codes,
                    split.ids,
                    split=split.label,
                    seed=seed,
                    keep_rollouts=split.name == "test",
                    progress=progress_bar.update if progress_bar is not None else None,
                    abstains=policy.abstains,
                    failures=policy.feature_failures,
                )
            )
            if progress_bar is not None:
                progress_bar.close()
    finally:
        policy.close()
    return evaluations


def report_saved_policy(
    policy: LearnedPolicy,
    path: Path,
    *,
    generated: int = DEFAULT_GENERATED,
    gen_seed: int = GENERATED_SEED,
    scale: tuple[float, float] | None = None,
    bar: Callable[[int, str], Any] | None = None,
) -> list[EvaluationReport]:
    """Evaluate a saved policy as ``twolip run`` does and write its report to ``path``; the
    repair rounds and refusals come from the model's own record."""
    from twolip.experiments.report import write_report
    from twolip.features.filtering import Verdict
    from twolip.induction.loop import RoundRecord

    game = get_game(policy.task)
    check_bound("generated", generated)
    if scale is not None and generated > 0:
        game.side_range(scale)
    evaluations = evaluate_splits(
        game,
        policy,
        seed=policy.seed,
        generated=generated,
        gen_seed=gen_seed,
        scale=scale,
        bar=bar,
    )
    rounds = [r for r in map(RoundRecord.from_json, policy.stats.get("rounds", [])) if r]
    verdicts = [Verdict(f.id, True, "kept") for f in policy.library]
    verdicts += [
        Verdict(str(r.get("feature_id")), False, str(r.get("reason", "")))
        for r in policy.stats.get("refused", [])
    ]
    write_report(
        path,
        title=f"twolip: {policy.task} from {len(policy.demonstrations)} demonstrations",
        game=game,
        policy=policy,
        demonstrations=demonstration_rollouts(game, policy),
        evaluations=evaluations,
        rounds=rounds,
        verdicts=verdicts,
        settings={
            "task": policy.task,
            "demonstrations": list(policy.demonstrations),
            "seed": policy.seed,
            **policy.settings,
        },
        usage=policy.stats.get("llm_usage"),
        results=result_rows(evaluations),
    )
    return evaluations


def demonstration_rollouts(game: Game, policy: LearnedPolicy) -> list[tuple[int, Rollout]]:
    """The demonstrations a policy was learned from, replayed: its recorded episodes, or the
    expert on the canonical instances it names."""
    if policy.episodes is None:
        canonical = game.canonical_codes()
        return [
            (i, rollout_codes(game, canonical[i], game.expert_codes)) for i in policy.demonstrations
        ]
    out = []
    for record in policy.episodes["episodes"]:
        state = game.validate(record["grid"])
        ro = Rollout(states=[state])
        for r, c in record["actions"]:
            state, reward, done = game.step_codes(state, (int(r), int(c)))
            ro.actions.append((int(r), int(c)))
            ro.rewards.append(reward)
            ro.dones.append(done)
            ro.states.append(state)
        out.append((int(record["id"]), ro))
    return out


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """A plain-text results table."""
    width = max(len(r["split"]) for r in rows)
    lines = [f"{'split':<{width}}  success  rate", f"{'-' * width}  -------  ----"]
    lines += [
        f"{r['split']:<{width}}  {r['success']:>3}/{r['total']:<3}  {r['rate']:.2f}" for r in rows
    ]
    return "\n".join(lines)
