"""Why ReachForTheStar fails with 5 demonstrations, and what a staircase test would change.

1. The guided policies (Figure-3 draws, seeds 0-9, learner seed = draw seed) under a given
   few-shot strategy (default ``screen-map-1000``; the library's default strategy is
   ``screen-map-1000-all``) are played on the canonical held-out instances 10-19 (this
   script's own rollouts, random generator seeded by the instance) and each failed episode is
   classed by its first step where the policy clicks a different kind of cell than the expert
   (an arrow while the expert builds the stairs, the other arrow, ...).
2. Where the grammar ranks "is any cell of the diagonal below the star still empty" (and its
   mirror image): the test that tells built stairs from unbuilt ones.
3. The oracle DSL (2000 programs, the few-shot settings) with and without those two programs
   appended: a diagnosis on the test split, never a choice of settings.

``--mirror never`` learns from the demonstrations alone (no mirror images), ``--guided-only``
prints part 1 alone.

Run:  nice -n 10 python studies/diagnose_reach_fewshot.py > results/offline/reach_fewshot.txt
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable
from dataclasses import replace

import numpy as np

import study_strategies  # noqa: F401  (registers the strategies the studies name)
from twolip.data import build_dataset, choose_demonstrations, collect_demonstrations
from twolip.evaluation import evaluate
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.parser import parse_program
from twolip.features.featurize import featurize
from twolip.features.library import FeatureLibrary, dsl_feature
from twolip.games import CodeGrid, Game, get_game
from twolip.games.grids import Action
from twolip.games.rollout import rollout_codes
from twolip.induction.oracle import oracle_library
from twolip.learner import FEW_SHOT, PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy
from twolip.splits import canonical_split

TASK = "ReachForTheStar"
STAIRS = [
    f"at_cell_with_value('star', shifted((1, 0), scanning({d}, cell_is_value('empty'), "
    "cell_is_value(None))))"
    for d in ("(1, -1)", "(1, 1)")
]


def first_divergence(
    game: Game, act: Callable[[CodeGrid, np.random.Generator], Action], codes: CodeGrid, seed: int
) -> tuple[str, ...] | None:
    """None if the policy wins; else (what the expert clicks, what the policy clicks) at the
    first step where they click different kinds of cell (or ("same kinds",) if never)."""
    rng = np.random.default_rng(seed)
    episode = rollout_codes(game, codes, lambda c: act(c, rng))
    if episode.success:
        return None
    for state, action in zip(episode.states, episode.actions, strict=False):
        clicked = game.tokens[state[action]]
        wanted = game.tokens[state[game.expert_codes(state)]]
        if clicked != wanted:
            return (wanted, clicked)
    return ("same kinds",)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strategy", default="screen-map-1000")
    ap.add_argument("--demos", type=int, default=5)
    ap.add_argument(
        "--mirror",
        choices=["guided", "never"],
        default="guided",
        help="learn from the demonstrations' mirror images too (the default)",
    )
    ap.add_argument("--guided-only", action="store_true", help="print part 1 alone")
    args = ap.parse_args()
    game = get_game(TASK)
    test = canonical_split(game, "test")

    mirrored = ", with mirror images" if args.mirror == "guided" else ""
    print(f"1. guided ({args.strategy}{mirrored}), {args.demos} demonstrations, canonical 10-19")
    kinds: Counter[tuple[str, ...]] = Counter()
    won = 0
    for seed in range(10):
        settings = LearnSettings(
            workers=1,
            learner=PolicyLearner(seed=seed),
            guided_strategies=(args.strategy,),
            guided_symmetries=args.mirror == "guided",
        )
        policy = learn_policy(TASK, choose_demonstrations(args.demos, seed), settings).policy
        for i, codes in zip(test.ids, test.codes, strict=True):
            how = first_divergence(game, policy.act, codes, i)
            if how is None:
                won += 1
            else:
                kinds[how] += 1
        policy.close()
    print(f"   won {won} of {10 * len(test.ids)}; failed episodes by first divergence:")
    for (wanted, *clicked), n in kinds.most_common():
        what = f"expert clicks {wanted}, policy {clicked[0]}" if clicked else wanted
        print(f"   {n:>4}  {what}")
    if args.guided_only:
        return

    print("\n2. grammar rank of the staircase tests (0-based, best-first enumeration)")
    programs = enumerate_programs(game.tokens, 40000)
    rank = {p.text: i for i, p in enumerate(programs)}
    extra = [parse_program(t, game.tokens) for t in STAIRS]
    for p in extra:
        print(f"   {rank.get(p.text, '>40000')!s:>7}  log prior {p.log_prior:.2f}  {p.text}")

    print(f"\n3. oracle DSL, 2000 programs, {args.demos} demonstrations, canonical 10-19")
    base = list(oracle_library(game, 2000))
    added = [dsl_feature(p.text, p.log_prior, 2001 + k) for k, p in enumerate(extra)]
    for name, library in (("2000 programs", base), ("+ the 2 staircase tests", base + added)):
        per = []
        for seed in range(10):
            demos = collect_demonstrations(game, choose_demonstrations(args.demos, seed))
            data = build_dataset(game, demos)
            feats = featurize(game, data, FeatureLibrary(library), workers=1)
            learner = replace(PolicyLearner(seed=seed), **FEW_SHOT)
            policy = learner.fit(game, demos, data, feats).policy_
            assert policy is not None
            per.append(evaluate(game, policy.act, test.codes, test.ids, split="test").success)
        print(f"   {name:<24} {sum(per):>3} of {10 * len(test.ids)}  per seed {per}")


if __name__ == "__main__":
    main()
