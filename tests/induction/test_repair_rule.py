"""The repair rule for a proposer whose features are judged one by one (the LLM's), the cap per
template, and the held-out check of a single proposer's rounds.

A scripted proposer offers a template's expansions, one per expert click of the demonstrations,
each true on that example only: every one of them lowers R*, which is exactly what a memorizing
expansion does.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tests.llm_libraries import LIBRARIES
from twolip.data import ContrastiveDataset, build_dataset, collect_demonstrations
from twolip.features.library import Feature
from twolip.games import get_game
from twolip.induction.loop import MAX_ACCEPTED_PER_TEMPLATE, RepairRequest, induce_library
from twolip.induction.portfolio import check_rounds
from twolip.learner import PolicyLearner

NIM = get_game("TwoPileNim")
MEMO = 40


class Memorizer:
    """Initial library: two honest Nim features; every repair: 40 one-hot memorizers."""

    name = "memorizer"

    def __init__(self, judges_features: bool) -> None:
        self.judges_features = judges_features
        self.columns: dict[str, npt.NDArray[np.bool_]] = {}

    def initial(self, game: object, data: ContrastiveDataset) -> list[Feature]:
        return [
            Feature(id=f"i{k}", name=n, kind="source", source=LIBRARIES["TwoPileNim"][n])
            for k, n in enumerate(("clicked_token", "top_of_pile"))
        ]

    def repair(self, request: RepairRequest) -> list[Feature]:
        positives = np.flatnonzero(request.data.y)
        out = []
        for j, row in enumerate(positives[:MEMO]):
            fid = f"r{request.round}m{j}"
            column = np.zeros(len(request.data), dtype=bool)
            column[row] = True
            self.columns[fid] = column
            src = f"def f(s, a):\n    return {j} < 0\n"  # never run: values come from values_of
            out.append(Feature(id=fid, name=f"memo[k={j}]", kind="source", source=src))
        return out

    def values_of(
        self, features: list[Feature], data: ContrastiveDataset
    ) -> npt.NDArray[np.bool_] | None:
        if not all(f.id in self.columns for f in features):
            return None
        return np.stack([self.columns[f.id] for f in features], axis=1)


def _data() -> ContrastiveDataset:
    return build_dataset(NIM, collect_demonstrations(NIM, [0, 1, 2, 3]))


def test_a_memorizing_template_gets_at_most_the_cap_per_round() -> None:
    data = _data()
    result = induce_library(NIM, data, Memorizer(judges_features=True), rounds=2, workers=1)
    first = result.rounds[0]
    assert 0 < len(first.accepted) <= MAX_ACCEPTED_PER_TEMPLATE
    assert first.r_star_after < first.r_star_before
    rule = [r for r in result.refusals if r.stage == "round 1" and r.kind == "repair rule"]
    assert len(first.proposed) > 2 * MAX_ACCEPTED_PER_TEMPLATE
    assert len(rule) == len(first.proposed) - len(first.accepted)
    assert all("at most 3 per template" in r.reason for r in rule)


def test_without_per_feature_judging_the_whole_reply_is_accepted() -> None:
    data = _data()
    result = induce_library(NIM, data, Memorizer(judges_features=False), rounds=1, workers=1)
    first = result.rounds[0]
    assert first.accepted == first.proposed  # every memorizer: what the cap prevents


def test_the_held_out_check_drops_rounds_that_only_memorize() -> None:
    data = _data()
    induced = induce_library(NIM, data, Memorizer(judges_features=True), rounds=2, workers=1)
    assert len(induced.library) > 2
    kept, checks = check_rounds(induced, data, PolicyLearner())
    scores = {c.after_round: c.held_out_accuracy for c in checks}
    assert scores[0] >= max(scores.values())  # memorizing adds nothing held out (ties: earlier)
    assert [f.name for f in kept.library] == ["clicked_token", "top_of_pile"]
    dropped = [r for r in kept.refusals if r.kind == "held-out check"]
    assert len(dropped) == len(induced.library) - 2
    assert kept.collisions.r_star >= induced.collisions.r_star
