"""Hash everything the built-in games produce, to check that a change is output-neutral.

For each built-in task: the canonical instances, their text and images, the expert's rollouts on
the canonical and on generated instances (default sizes and ``--scale 1,2``), the gymnasium
environment's first steps, the mirror images of demonstrations, the LLM's view of a
demonstration, and the held-out rollouts (every click) of a policy learned offline from 3
demonstrations. One SHA-256 prefix per (task, part) is written to OUT. Run it on two commits
and diff the files: identical hashes mean identical games, data and held-out traces.
Run: python scripts/fingerprint_games.py OUT.json [--tasks Chase,TwoPileNim] [--no-learn]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from collections.abc import Iterable
from typing import Any

import numpy as np

from twolip.data import collect_demonstrations, mirrored_demonstration
from twolip.evaluation import evaluate
from twolip.games import get_game, rollout_codes
from twolip.games.env import GridGameEnv
from twolip.splits import canonical_split

BUILT_IN = ("TwoPileNim", "CheckmateTactic", "StopTheFall", "ReachForTheStar", "Chase")
TRANSFER = "ReachTheCorner"


def _digest(parts: Iterable[Any]) -> str:
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(repr((part.shape, str(part.dtype))).encode())
            h.update(np.ascontiguousarray(part).tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def _rollouts(game: Any, grids: list[Any]) -> str:
    parts: list[Any] = []
    for codes in grids:
        ro = rollout_codes(game, codes, game.expert_codes, horizon=200)
        parts += [codes, ro.actions, ro.rewards, ro.dones, ro.states[-1]]
    return _digest(parts)


def fingerprint(task: str, learn: bool) -> dict[str, str]:
    game = get_game(task)
    canonical = game.canonical_codes()
    out = {
        "canonical": _digest(canonical),
        "text": _digest(game.to_text(c) for c in canonical),
        "legend": _digest([game.legend()]),
        "render": _digest(game.render(c, action=(0, 0)) for c in canonical[:3]),
        "expert_canonical": _rollouts(game, canonical),
        "generated": _digest(game.generate_codes(100, np.random.default_rng(2026))),
        "expert_generated": _rollouts(game, game.generate_codes(30, np.random.default_rng(12345))),
        "scaled": _rollouts(game, game.generate_codes(10, np.random.default_rng(7), (1, 2))),
        "attributes": _digest(
            [game.tokens, game.dsl_tokens, game.rules, game.mirror_symmetric, game.versus_computer]
        ),
    }
    env = GridGameEnv(task, instance=3)
    obs, _ = env.reset(seed=0)
    steps: list[Any] = [obs]
    for _ in range(5):
        obs, reward, term, trunc, _ = env.step(np.array(game.expert_codes(env._codes)))
        steps += [obs, float(reward), term, trunc]
        if term:
            break
    out["env"] = _digest(steps)
    demos = collect_demonstrations(game, [0, 1, 2])
    out["demonstrations"] = _digest(
        [*(s for d in demos for s in d.states), [d.actions for d in demos]]
    )
    if game.mirror_symmetric:
        mirrored = [mirrored_demonstration(game, d) for d in demos]
        out["mirrored"] = _digest(
            [*(s for d in mirrored for s in d.states), [d.actions for d in mirrored]]
        )
    from twolip.llm.encoding import encode_demonstrations

    out["llm_view"] = _digest([encode_demonstrations(game, demos, 10**6).text])
    if learn:
        from twolip.pipeline import LearnSettings, learn_policy

        result = learn_policy(task, [0, 1, 2], LearnSettings())
        policy = result.policy
        split = canonical_split(game, "test")
        report = evaluate(
            game, policy.act, split.codes, split.ids, split="test", keep_rollouts=True
        )
        out["held_out"] = _digest(
            [[(e.instance, e.success, e.steps) for e in report.episodes]]
            + [ro.actions for ro in report.rollouts]
        )
        policy.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="where the hashes are written (JSON)")
    ap.add_argument("--tasks", default=",".join((*BUILT_IN, TRANSFER)))
    ap.add_argument("--no-learn", action="store_true", help="leave out the learned policies")
    args = ap.parse_args()
    result: dict[str, dict[str, str]] = {}
    for task in args.tasks.split(","):
        result[task] = fingerprint(task, learn=not args.no_learn)
        print(task, json.dumps(result[task]), flush=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
