"""Is there a Chase rule of about 20 literals in the guided proposer's feature space that plays as
well as the learned one? Evidence for the 20-literal readability target, which Chase misses (39).

The expert has thirteen cases (four corners, each: draw beside the rabbit, else step sideways if
free, else step up or down; and wait). Here hand-written rules over the DSL programs the guided
proposer can offer (its token library, the rotation, mirror, ray and corner families) are rolled
out beside learned MAP rules (the default strategies', the few-shot strategies' with the
symmetric families, and the default strategies with the corner and mirror families), each by
its MAP rule alone (a random cell where it admits none), on the canonical training layouts 0-9
and on two sets of generated instances (seeds 777 and 4242, the study's; never the canonical
test split). The hand rules are a probe of the feature space, not a policy anybody ships: each
one was written to mirror the expert's cases as compactly as the programs allow.

Run:  python studies/diagnose_chase_compact.py [--generated 100]
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence

import numpy as np

import study_strategies  # noqa: F401  (registers the strategies the studies name)
from twolip.data import DatasetSettings, collect_demonstrations
from twolip.evaluation import evaluate
from twolip.features.engine import FeatureEngine
from twolip.features.featurize import evaluate_features
from twolip.features.library import Feature, FeatureLibrary, dsl_feature
from twolip.features.readable import readable_names
from twolip.games import CodeGrid, get_game
from twolip.learner import PolicyLearner
from twolip.pipeline import LearnSettings, learn_policy

UP, DOWN, LEFT, RIGHT = (-1, 0), (1, 0), (0, -1), (0, 1)
Clause = list[tuple[str, bool]]


def near(subject: str, step: tuple[int, int], value: str) -> str:
    """``step(subject) = value``: the cell beside a ``subject`` token holds ``value``."""
    return f"at_cell_with_value('{subject}', shifted({step}, cell_is_value('{value}')))"


def clicked(value: str, step: tuple[int, int] | None = None) -> str:
    """The clicked cell (or the cell ``step`` from it) holds ``value``."""
    if step is None:
        return f"at_action_cell(cell_is_value('{value}'))"
    return f"at_action_cell(shifted({step}, cell_is_value('{value}')))"


def agent_in_line(step: tuple[int, int]) -> str:
    """Scanning from the rabbit by ``step``, the agent comes before the board's edge."""
    return f"at_cell_with_value('target', scanning({step}, cell_is_value('agent'), cell_is_value(None)))"


# Not cornered: no wall left or right of the rabbit, or none above and below it.
WAIT: list[Clause] = [
    [(clicked("wall"), True), (f"any_mirror({near('target', RIGHT, 'wall')})", False)],
    [
        (clicked("wall"), True),
        (near("target", UP, "wall"), False),
        (near("target", DOWN, "wall"), False),
    ],
]
# Draw the empty cell beside the cornered rabbit, against the same wall.
DRAW: Clause = [
    (clicked("empty"), True),
    (f"any_mirror({clicked('target', RIGHT)})", True),
    (f"any_mirror({near('target', RIGHT, 'wall')})", True),
    (f"any_rotation({clicked('wall', DOWN)})", True),
]
# Once a block stands beside the rabbit, walk sideways towards its corner while free.
SIDEWAYS: list[Clause] = [
    [
        (clicked("left_arrow"), True),
        (near("target", RIGHT, "drawn"), True),
        (near("agent", LEFT, "empty"), True),
    ],
    [
        (clicked("right_arrow"), True),
        (near("target", LEFT, "drawn"), True),
        (near("agent", RIGHT, "empty"), True),
    ],
]

RULES: dict[str, list[Clause]] = {
    "up/down when in line below/above the rabbit": [
        *WAIT,
        DRAW,
        *SIDEWAYS,
        [(clicked("up_arrow"), True), (agent_in_line(DOWN), True)],
        [(clicked("down_arrow"), True), (agent_in_line(UP), True)],
    ],
    "up/down when the rabbit is at that wall and the agent beside a wall": [
        *WAIT,
        DRAW,
        *SIDEWAYS,
        [
            (clicked("up_arrow"), True),
            (near("target", UP, "wall"), True),
            (f"any_mirror({near('agent', RIGHT, 'wall')})", True),
        ],
        [
            (clicked("down_arrow"), True),
            (near("target", DOWN, "wall"), True),
            (f"any_mirror({near('agent', RIGHT, 'wall')})", True),
        ],
    ],
}


# The corner family's test (``both`` under ``any_rotation``): walls on two adjacent sides.
CORNER = f"any_rotation(both({near('target', UP, 'wall')}, {near('target', RIGHT, 'wall')}))"
DRAWN_BESIDE = f"any_mirror({near('target', RIGHT, 'drawn')})"
RULES["the rabbit in a corner (the corner family)"] = [
    [(clicked("wall"), True), (CORNER, False)],
    [(clicked("empty"), True), (CORNER, True), (f"any_mirror({clicked('target', RIGHT)})", True)],
    *SIDEWAYS,
    [(clicked("up_arrow"), True), (near("target", UP, "wall"), True), (DRAWN_BESIDE, True)],
    [(clicked("down_arrow"), True), (near("target", DOWN, "wall"), True), (DRAWN_BESIDE, True)],
]


def mirror_image(clause: Clause) -> Clause:
    """The clause seen in a mirror: every column step negated, the left and right arrows swapped."""
    swap = {"(0, 1)": "(0, -1)", "(0, -1)": "(0, 1)", "'left_arrow'": "'right_arrow'"}
    swap["'right_arrow'"] = "'left_arrow'"
    pattern = re.compile("|".join(re.escape(k) for k in swap))
    return [(pattern.sub(lambda m: swap[m.group(0)], text), positive) for text, positive in clause]


# The learned default rule (first block of the output) with each clause written for one side
# replaced by the mirror image of its partner: two symmetric clauses and four mirror pairs.
_DRAW_RIGHT: Clause = [
    (clicked("empty"), True),
    (near("empty", DOWN, "empty"), True),
    (clicked("target", LEFT), True),
    (near("target", LEFT, "empty"), False),
]
_SYMMETRIC_HALF: list[Clause] = [
    _DRAW_RIGHT,
    [
        (clicked("wall"), True),
        ("at_cell_with_value('drawn', cell_is_value('drawn'))", False),
        (near("target", DOWN, "empty"), True),
        (near("target", UP, "empty"), True),
    ],
    [
        (clicked("wall"), True),
        (near("target", LEFT, "empty"), True),
        (near("target", RIGHT, "empty"), True),
    ],
    [
        (clicked("left_arrow"), True),
        (near("target", RIGHT, "drawn"), True),
        (near("agent", LEFT, "empty"), True),
    ],
    [
        (clicked("up_arrow"), True),
        (near("agent", RIGHT, "empty"), False),
        (near("target", UP, "empty"), False),
    ],
    [
        (clicked("down_arrow"), True),
        (near("target", DOWN, "empty"), False),
        (near("agent", LEFT, "empty"), False),
    ],
]
RULES["the learned rule made mirror-symmetric"] = [
    c
    for half in _SYMMETRIC_HALF
    for c in ([half] if sorted(mirror_image(half)) == sorted(half) else [half, mirror_image(half)])
]


LEARNED: tuple[tuple[str, ...] | None, ...] = (
    None,
    ("screen-map-1000-rays-rotations",),
    ("screen-map-wide-rotations-mirrors",),
    ("split-corners-mirrors", "screen-map-corners-mirrors", "screen-map-wide-corners-mirrors"),
)
"""Guided, demonstrations 0-9, learner seed 0: the default strategies, the two few-shot
strategies with the symmetric families (their libraries hold every program the first hand rules
use), and the default strategies with the corner and mirror families."""


class RulePolicy:
    """A hand-written DNF over DSL programs, acting as a MAP rule does: a random admitted cell,
    or a random cell when it admits none."""

    def __init__(self, rule: list[Clause], tokens: Sequence[str]) -> None:
        programs = sorted({text for clause in rule for text, _ in clause})
        self.library = FeatureLibrary([dsl_feature(t, 0.0, i) for i, t in enumerate(programs)])
        self.column = {t: i for i, t in enumerate(programs)}
        self.rule = rule
        self.names = dict(zip(programs, readable_names(self.library, tokens), strict=True))
        self.engine: FeatureEngine | None = None

    @property
    def literals(self) -> int:
        return sum(len(clause) for clause in self.rule)

    def __str__(self) -> str:
        return " or ".join(
            "("
            + " and ".join(
                self.names[t] if positive else f"not {self.names[t]}" for t, positive in c
            )
            + ")"
            for c in self.rule
        )

    def act(self, codes: CodeGrid, rng: np.random.Generator) -> tuple[int, int]:
        if self.engine is None:
            self.engine = FeatureEngine(get_game("Chase"), self.library)
        masks = self.engine.masks(codes)
        admitted = np.zeros(codes.shape, dtype=bool)
        for clause in self.rule:
            cells = np.ones(codes.shape, dtype=bool)
            for text, positive in clause:
                cells &= masks[self.column[text]] if positive else ~masks[self.column[text]]
            admitted |= cells
        choices = np.argwhere(admitted) if admitted.any() else np.argwhere(np.ones_like(admitted))
        r, c = choices[rng.integers(len(choices))]
        return int(r), int(c)


BLOCKED_SOURCE = """def f(s, a):
    h, w = len(s), len(s[0])
    def first(token):
        for r in range(h):
            for c in range(w):
                if s[r][c] == token:
                    return r, c
        return None
    def at(r, c):
        return s[r][c] if 0 <= r < h and 0 <= c < w else None
    t, g = first('target'), first('agent')
    if t is None or g is None:
        return False
    right = at(t[0], t[1] + 1) == 'drawn' and at(g[0], g[1] - 1) != 'empty'
    left = at(t[0], t[1] - 1) == 'drawn' and at(g[0], g[1] + 1) != 'empty'
    return right or left
"""
"""The expert's "go up or down" test, which no DSL program makes: a block stands beside the
rabbit and the agent's way toward the corner (the other side) is not empty."""
PROXY = f"any_mirror({near('agent', RIGHT, 'wall')})"
"""What the rule learned with the corner family tests instead: a wall beside the agent."""


def blocked_versus_proxy(tokens: Sequence[str]) -> str:
    """Whether the demonstrations (0-9, their contrastive dataset) tell the two tests apart."""
    game = get_game("Chase")
    data = DatasetSettings().build(game, collect_demonstrations(game, list(range(10))), seed=0)
    features = [
        dsl_feature(PROXY, 0.0, 1),
        Feature("f2", "blocked toward the corner", "source", BLOCKED_SOURCE),
    ]
    _, X, errors = evaluate_features(game, data, features, workers=1)
    if any(errors):
        return f"could not evaluate: {errors}"
    differ = int((X[:, 0] != X[:, 1]).sum())
    engine = FeatureEngine(game, FeatureLibrary(features), workers=1)
    seen = differ_states = 0
    for codes in game.generate_codes(100, np.random.default_rng(777)):
        for _ in range(200):  # the expert's own states
            masks = engine.masks(codes)
            seen += 1
            differ_states += bool((masks[0] != masks[1]).any())
            codes, _, done = game.step_codes(codes, game.expert_codes(codes))
            if done:
                break
    engine.close()
    name = readable_names(FeatureLibrary(features[:1]), tokens)[0]
    return (
        f"'{name}' and 'blocked toward the corner' differ on {differ} of the {len(data)} "
        f"examples of demonstrations 0-9, and in {differ_states} of the {seen} states the "
        "expert visits on generated 777"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--generated", type=int, default=100)
    args = ap.parse_args()
    game = get_game("Chase")
    boards = {
        "train 0-9": game.canonical_codes()[:10],
        "generated 777": game.generate_codes(args.generated, np.random.default_rng(777)),
        "generated 4242": game.generate_codes(args.generated, np.random.default_rng(4242)),
    }
    policies: list[tuple[str, int, str, object]] = []
    opened = []
    for strategies in LEARNED:
        settings = LearnSettings(
            workers=1, learner=PolicyLearner(seed=0), guided_strategies=strategies
        )
        learned = learn_policy("Chase", list(range(10)), settings).policy
        acting = learned.with_map()
        opened += [acting, learned]
        label = "the defaults" if strategies is None else f"strategies {', '.join(strategies)}"
        map_rule = learned.map_particle
        policies.append(
            (f"learned MAP rule ({label})", map_rule.num_literals, str(learned), acting.act)
        )
    for label, rule in RULES.items():
        hand = RulePolicy(rule, game.tokens)
        policies.append((f"hand-written: {label}", hand.literals, str(hand), hand.act))
    for label, literals, text, act in policies:
        print(f"{label}: {literals} literals")
        print(f"  {text}")
        scores = []
        for name, codes in boards.items():
            res = evaluate(game, act, codes, list(range(len(codes))), split=name)  # type: ignore[arg-type]
            scores.append(f"{name} {res.success}/{len(codes)}")
        print("  " + "; ".join(scores))
    for p in opened:
        p.close()
    print(blocked_versus_proxy(game.tokens))


if __name__ == "__main__":
    main()
