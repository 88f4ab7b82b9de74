"""Why the dsl Chase policy fails on generated (larger) boards: evidence, three ways.

1. The MAP rule, clause by clause, with how each clause picks the cell it clicks: by the cell's
   own token (``click = left_arrow``) or only through anchors (``down-left(click) = off-grid``:
   a cell of the bottom row or left column; ``right(click) = down_arrow``: the cell left of the
   down arrow; the first ``drawn`` or ``empty`` cell in scan order).
2. The MAP policy rolled out on larger generated instances: the first state where its click
   differs from the expert's (a click with the same next state counts as the same), whether it
   abstained there (admitted no cell), and whether the expert's cell was admitted.
3. A counterfactual: the same boards with the four arrows moved into a bottom-row run in the
   order up, down, left, right (as in most training layouts), and also without the blocks
   (``drawn``) the generator sometimes pre-places (no canonical layout starts with one).

Run:  nice -n 10 python studies/diagnose_chase_larger.py [--generated 30] [--gen-seed 2026]
      [--method lpp]   (the LPP baseline, twolip.baselines.lpp, instead of dsl)
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from twolip.baselines.lpp import lpp_settings
from twolip.evaluation import evaluate
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import clicked_cell_test
from twolip.features.engine import FeatureEngine
from twolip.games import CodeGrid, Game, get_game
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy
from twolip.policy.learned import LearnedPolicy

ARROWS = ("up_arrow", "down_arrow", "left_arrow", "right_arrow")


def click_token(policy: LearnedPolicy, feature: int) -> str | None:
    """The token a ``click = X`` DSL feature tests, else None."""
    f = policy.library[feature]
    if f.kind != "dsl":
        return None
    test = clicked_cell_test(parse_program(f.source, get_game(policy.task).tokens).tree)
    return None if test is None else test.value


def print_rule(policy: LearnedPolicy) -> None:
    names = policy.feature_names()
    rule = policy.map_particle
    print(f"MAP rule: {rule.num_clauses} clauses, {rule.num_literals} literals")
    for k, clause in enumerate(rule.clauses):
        picks = [t for j, p in clause if p and (t := click_token(policy, j)) is not None]
        how = f"clicks: {picks[0]}" if picks else "clicks: no token named, anchors only"
        lits = " and ".join(names[j] if p else f"not {names[j]}" for j, p in clause)
        print(f"  [{k}] ({how}) {lits}")


def particles_naming(policy: LearnedPolicy) -> None:
    """How many particles (and how much weight) press each arrow by its token somewhere."""
    for arrow in ARROWS:
        hits = [
            k
            for k, rule in enumerate(policy.particles)
            if any(p and click_token(policy, j) == arrow for c in rule.clauses for j, p in c)
        ]
        weight = float(sum(policy.weights[k] for k in hits))
        print(
            f"  particles with `click = {arrow}`: {len(hits)} of {len(policy.particles)} "
            f"(weight {weight:.3f})"
        )


def kind_of(game: Game, codes: CodeGrid, cell: tuple[int, int]) -> str:
    tok = game.tokens[codes[cell]]
    if tok == "empty":
        t = np.argwhere(codes == game.code["target"])[0]
        near = abs(int(t[0]) - cell[0]) + abs(int(t[1]) - cell[1]) == 1
        return "draw beside rabbit" if near else "draw elsewhere"
    return "wait (wall)" if tok == "wall" else tok


def first_divergences(policy: LearnedPolicy, instances: list[CodeGrid]) -> None:
    """Roll the MAP policy out as ``evaluate`` does; tally the first divergence of each failure."""
    game = get_game("Chase")
    acting = policy.with_map()
    rule = policy.map_particle
    used = list(rule.features)
    engine = FeatureEngine(game, policy.library.subset(used))
    local = rule.remap([used.index(i) if i in used else -1 for i in range(len(policy.library))])
    tally: Counter[str] = Counter()
    wins = 0
    for i, start in enumerate(instances):
        rng = np.random.default_rng([policy.seed, i])
        codes, seen, done, reward = start, None, False, 0.0
        for _ in range(200):
            expert = game.expert_codes(codes)
            admitted = local.evaluate_masks(engine.masks(codes))
            action = acting.act(codes, rng)
            nxt, reward, done = game.step_codes(codes, action)
            same = np.array_equal(nxt, game.step_codes(codes, expert)[0])
            if seen is None and not same:
                what = (
                    "abstains" if not admitted.any() else f"clicks {kind_of(game, codes, action)}"
                )
                ok = "admitted" if admitted[expert] else "not admitted"
                seen = (
                    f"expert: {kind_of(game, codes, expert):<18} policy {what:<24} (expert's {ok})"
                )
            codes = nxt
            if done:
                break
        wins += bool(done and reward > 0)
        if not (done and reward > 0) and seen is not None:
            tally[seen] += 1
    acting.close()
    engine.close()
    print(f"MAP policy wins {wins}/{len(instances)}; first divergence of each failure:")
    for what, n in tally.most_common():
        print(f"  {n:>3}  {what}")


def conventions(game: Game, boards: list[CodeGrid]) -> str:
    """How many boards follow the training layouts' habits that the MAP rule's anchors encode."""
    bottom = run = up_left_of_down = left_right_of_down = drawn = 0
    for b in boards:
        at = {a: tuple(int(x) for x in np.argwhere(b == game.code[a])[0]) for a in ARROWS}
        bottom += all(r == b.shape[0] - 1 for r, _ in at.values())
        rows = {r for r, _ in at.values()}
        cols = sorted(c for _, c in at.values())
        run += len(rows) == 1 and cols == list(range(cols[0], cols[0] + 4))
        d = at["down_arrow"]
        up_left_of_down += at["up_arrow"] == (d[0], d[1] - 1)
        left_right_of_down += at["left_arrow"] == (d[0], d[1] + 1)
        drawn += bool((b == game.code["drawn"]).any())
    n = len(boards)
    return (
        f"all arrows on the bottom row {bottom}/{n}; in one horizontal run {run}/{n}; up arrow "
        f"left of the down arrow {up_left_of_down}/{n}; left arrow right of it "
        f"{left_right_of_down}/{n}; a block (drawn) at the start {drawn}/{n}"
    )


def canonical_arrows(
    game: Game, codes: CodeGrid, rng: np.random.Generator, clear: bool
) -> CodeGrid:
    """The board with its arrows walled over and a new bottom wall row holding ^ v < > in a run."""
    out = codes.copy()
    for arrow in ARROWS:
        out[out == game.code[arrow]] = game.code["wall"]
    if clear:
        out[out == game.code["drawn"]] = game.code["empty"]
    row = np.full((1, out.shape[1]), game.code["wall"], dtype=np.int8)
    hi = out.shape[1] - 4  # boards of width 5 or less leave no room for the usual offset
    col = int(rng.integers(1, hi)) if hi > 1 else 0
    for k, arrow in enumerate(ARROWS):
        row[0, col + k] = game.code[arrow]
    return np.concatenate([out, row])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--generated", type=int, default=30)
    ap.add_argument("--gen-seed", type=int, default=2026)
    ap.add_argument("--programs", type=int, default=1000)
    ap.add_argument("--method", choices=["dsl", "lpp"], default="dsl")
    args = ap.parse_args()
    game = get_game("Chase")
    if args.method == "lpp":
        settings = lpp_settings(0, args.programs, workers=1)
    else:
        settings = LearnSettings(
            proposer="dsl", programs=args.programs, workers=1, learner=PolicyLearner(seed=0)
        )
    policy = learn_policy("Chase", list(range(10)), settings).policy
    print(f"{args.method}, Chase demonstrations 0-9, {args.programs} programs, learner seed 0")
    print_rule(policy)
    particles_naming(policy)
    n = args.generated
    larger = game.generate_codes(n, np.random.default_rng(args.gen_seed), (1, 2))
    usual = game.generate_codes(n, np.random.default_rng(args.gen_seed))
    train = game.canonical_codes()[:10]
    print("\nlayout habits: training layouts 0-9: " + conventions(game, train))
    print(f"  larger generated: {conventions(game, larger)}")
    print(f"  usual generated:  {conventions(game, usual)}")
    print(f"\nlarger generated instances (scale 1,2; seed {args.gen_seed}):")
    first_divergences(policy, larger)
    print("\ncounterfactual (posterior policy, as evaluated):")
    for label, boards in (("larger", larger), ("usual sizes", usual)):
        rng = np.random.default_rng(0)
        moved = [canonical_arrows(game, c, rng, clear=False) for c in boards]
        rng = np.random.default_rng(0)
        cleared = [canonical_arrows(game, c, rng, clear=True) for c in boards]
        reports = []
        for boards_ in (boards, moved, cleared):
            assert all(game.solves_codes(c) for c in boards_)
            reports.append(evaluate(game, policy.act, boards_, list(range(n)), split="x"))
        if boards is larger:
            as_generated = reports[0]
        counts = [r.success for r in reports]
        print(
            f"  {label:<12} as generated {counts[0]}/{n}; arrows in a bottom-row run ^v<> "
            f"{counts[1]}/{n}; and no pre-placed blocks {counts[2]}/{n}"
        )
    blocked = [i for i, c in enumerate(larger) if (c == game.code["drawn"]).any()]
    if blocked:
        cleared_only = [larger[i].copy() for i in blocked]
        for c in cleared_only:
            c[c == game.code["drawn"]] = game.code["empty"]
        pairs = [(i, c) for i, c in zip(blocked, cleared_only, strict=True) if game.solves_codes(c)]
        solvable = [i for i, _ in pairs]
        before = sum(as_generated.episodes[i].success for i in solvable)  # the same rollouts
        after = evaluate(game, policy.act, [c for _, c in pairs], solvable, split="x")
        print(
            f"  larger boards with pre-placed blocks: {len(blocked)}/{n}; of the "
            f"{len(solvable)} the expert still solves once they are cleared, the posterior "
            f"wins {before} as generated and {after.success} cleared (arrows left as "
            f"they are)"
        )
    policy.close()


if __name__ == "__main__":
    main()
