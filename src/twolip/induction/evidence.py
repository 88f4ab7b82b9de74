"""Collision evidence for the repair prompt (paper Section 3.6): representative expert and
other clicks of the top mixed buckets, shown as boards, clicks and differences between states."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset, Demonstration
from twolip.features.collisions import Bucket
from twolip.games import CodeGrid
from twolip.induction.loop import RepairRequest
from twolip.induction.prompting import names_text
from twolip.llm.views import click_text, grid_text, state_differences

POSITIVES_PER_BUCKET = 2
NEGATIVES_PER_BUCKET = 3
MAX_TRUE_FEATURES_CHARS = 1200


@dataclass(frozen=True)
class _Example:
    label: str  # P1, N2...
    row: int
    state: int
    cell: tuple[int, int]
    positive: bool


def _state_distance(a: CodeGrid, b: CodeGrid) -> int:
    """Cells that differ; boards of different sizes count as differing everywhere and more."""
    if a.shape != b.shape:
        return max(a.size, b.size) + 1
    return int(np.count_nonzero(a != b))


def representatives(
    data: ContrastiveDataset,
    bucket: Bucket,
    n_pos: int = POSITIVES_PER_BUCKET,
    n_neg: int = NEGATIVES_PER_BUCKET,
) -> tuple[list[int], list[int]]:
    """Representative positive and negative rows of a mixed bucket.

    Positives: the bucket's first, then the one from another state that differs most from its
    state. Negatives: first those in the same state as a chosen positive (the click nearest to
    that positive's click, then clicks far from those already chosen), leaving one slot when
    other states have negatives; then negatives from the states that differ most from the first
    positive's state. Ties go to the lower row, so the choice is deterministic.
    """
    rows = bucket.rows
    pos = [int(r) for r in rows[data.y[rows]]]
    neg = [int(r) for r in rows[~data.y[rows]]]
    if not pos or not neg:
        return pos[:n_pos], neg[:n_neg]
    first = pos[0]
    s0 = int(data.state_of[first])
    chosen_pos = [first]
    distance_cache: dict[int, int] = {}

    def dist(s: int) -> int:
        if s not in distance_cache:
            distance_cache[s] = _state_distance(data.states[s0], data.states[s])
        return distance_cache[s]

    others = [r for r in pos[1:] if int(data.state_of[r]) != s0]
    if others:
        chosen_pos.append(max(others, key=lambda r: (dist(int(data.state_of[r])), -r)))
    for r in pos[1:]:
        if len(chosen_pos) >= n_pos:
            break
        if r not in chosen_pos:
            chosen_pos.append(r)
    chosen_pos = chosen_pos[:n_pos]

    pos_state = {int(data.state_of[r]): r for r in reversed(chosen_pos)}
    same = [r for r in neg if int(data.state_of[r]) in pos_state]
    other = [r for r in neg if int(data.state_of[r]) not in pos_state]
    room = n_neg - 1 if other else n_neg
    chosen: list[int] = []
    if same:
        cells = data.cells

        def gap(r: int, to: int) -> int:
            return int(np.abs(cells[r] - cells[to]).sum())

        nearest = min(same, key=lambda r: (gap(r, pos_state[int(data.state_of[r])]), r))
        chosen.append(nearest)
        while len(chosen) < min(room, len(same)):
            rest = [r for r in same if r not in chosen]
            chosen.append(max(rest, key=lambda r: (min(gap(r, c) for c in chosen), -r)))
    ranked = sorted(other, key=lambda r: (-dist(int(data.state_of[r])), r))
    picked_states: set[int] = set()
    for r in ranked:  # one per state first, so the examples show different boards
        if len(chosen) >= n_neg:
            break
        if int(data.state_of[r]) not in picked_states:
            chosen.append(r)
            picked_states.add(int(data.state_of[r]))
    for r in [*ranked, *same]:
        if len(chosen) >= n_neg:
            break
        if r not in chosen:
            chosen.append(r)
    return chosen_pos, chosen[:n_neg]


def _demo_steps(data: ContrastiveDataset) -> npt.NDArray[np.int64]:
    """Step index of every state within its demonstration."""
    steps = np.zeros(len(data.states), dtype=np.int64)
    for s in range(1, len(data.states)):
        same = data.state_demo[s] == data.state_demo[s - 1]
        steps[s] = steps[s - 1] + 1 if same else 0
    return steps


def encode_collisions(
    request: RepairRequest, demos: Sequence[Demonstration], budget: int
) -> tuple[str, list[str]]:
    """The top buckets' examples as text of at most ``budget`` characters, and what was cut.

    Cuts, in order, until it fits: full grids but the first of each bucket; all full grids;
    examples down to 1 positive and 2 negatives, then 1 and 1; buckets from the last; the text.
    """
    buckets = request.collisions.mixed[: max(1, request.top_buckets)]
    if not buckets:
        return "No mixed buckets remain.", []
    levels: list[tuple[str, int, int, int]] = [
        ("all", POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET, len(buckets)),
        ("first", POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET, len(buckets)),
        ("none", POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET, len(buckets)),
        ("none", 1, 2, len(buckets)),
        ("none", 1, 1, len(buckets)),
    ]
    levels.extend(("none", 1, 1, m) for m in range(len(buckets) - 1, 0, -1))
    notes_for = {
        "first": "full grids shown only for the first state of each bucket",
        "none": "no full grids shown",
    }
    steps = _demo_steps(request.data)
    text = ""
    notes: list[str] = []
    for grids, n_pos, n_neg, n_buckets in levels:
        notes = []
        if grids in notes_for:
            notes.append(notes_for[grids])
        if (n_pos, n_neg) != (POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET):
            notes.append(f"at most {n_pos} positive and {n_neg} negative example(s) per bucket")
        if n_buckets < len(buckets):
            notes.append(f"only the first {n_buckets} of {len(buckets)} buckets shown")
        blocks = [
            _bucket_text(request, demos, steps, i, b, grids, n_pos, n_neg)
            for i, b in enumerate(buckets[:n_buckets])
        ]
        header = (
            f"{request.collisions.n_mixed} mixed bucket(s) in all, {request.collisions.n_pairs} "
            f"positive-negative pair(s), R* = {request.collisions.r_star:.4f}. The top "
            f"{len(buckets)} by pairs follow."
        )
        if notes:
            header += " Omitted to fit the prompt budget: " + "; ".join(notes) + "."
        text = "\n\n".join([header, *blocks])
        if len(text) <= budget:
            return text, notes
    marker = "\n[... collision evidence cut here to fit the prompt budget]"
    cut = max(0, budget - len(marker))
    notes.append(f"the text after character {cut} was cut")
    return (text[:cut] + marker)[: max(0, budget)], notes


def _bucket_text(
    request: RepairRequest,
    demos: Sequence[Demonstration],
    steps: npt.NDArray[np.int64],
    index: int,
    bucket: Bucket,
    grids: str,
    n_pos: int,
    n_neg: int,
) -> str:
    data, game, library = request.data, request.game, request.library
    pos, neg = representatives(data, bucket, n_pos, n_neg)
    examples = [
        _Example(f"P{i + 1}", r, int(data.state_of[r]), _cell(data, r), True)
        for i, r in enumerate(pos)
    ] + [
        _Example(f"N{i + 1}", r, int(data.state_of[r]), _cell(data, r), False)
        for i, r in enumerate(neg)
    ]
    true_names = [library[int(j)].name for j in np.flatnonzero(request.X[bucket.rows[0]])]
    lines = [
        f"## Bucket {index + 1}: {bucket.n_pos} expert click(s) and {bucket.n_neg} other "
        f"click(s) share one feature vector ({bucket.pairs} pair(s)).",
        "Features true on every example of this bucket: "
        + names_text(true_names, MAX_TRUE_FEATURES_CHARS)
        + ("; every other feature is false." if true_names else " (all features are false)."),
    ]
    letters: dict[int, str] = {}
    n_demos = int(data.state_demo.max()) + 1 if len(data.state_demo) else 0
    for ex in examples:
        if ex.state not in letters:
            letters[ex.state] = chr(ord("A") + len(letters))
            d = int(data.state_demo[ex.state])
            where = f"demonstration {d + 1}, step {int(steps[ex.state])}"
            if len(demos) == n_demos:
                where += f" (instance {demos[d].instance_id})"
            codes = data.states[ex.state]
            lines.append(
                f"State {letters[ex.state]} = {where}, {codes.shape[0]}x{codes.shape[1]} grid."
            )
            if grids == "all" or (grids == "first" and len(letters) == 1):
                lines.append(grid_text(game, codes))
        codes = data.states[ex.state]
        tok = game.tokens[int(codes[ex.cell])]
        kind = "positive: the expert's click" if ex.positive else "negative: not the expert's"
        lines.append(
            f"{ex.label} ({kind}) in state {letters[ex.state]}: click "
            f"({ex.cell[0]}, {ex.cell[1]}), which holds {tok}"
        )
        lines.append(click_text(game, codes, ex.cell))
        if ex is not examples[0]:
            ref = examples[0]
            ref_tok = game.tokens[int(data.states[ref.state][ref.cell])]
            if ex.state == ref.state:
                diff = (
                    f"same state as {ref.label}; clicked {tok} vs {ref_tok}; offset from "
                    f"{ref.label}'s click ({ex.cell[0] - ref.cell[0]:+d}, "
                    f"{ex.cell[1] - ref.cell[1]:+d})"
                )
            else:
                a, b = letters[ref.state], letters[ex.state]
                states_diff = state_differences(game, data.states[ref.state], codes)
                if codes.shape == data.states[ref.state].shape:
                    states_diff = f"(as token in {a}/token in {b}) {states_diff}"
                diff = f"clicked {tok} vs {ref_tok}; board {b} vs board {a}: {states_diff}"
            lines.append(f"    compared with {ref.label}: {diff}")
    return "\n".join(lines)


def _cell(data: ContrastiveDataset, row: int) -> tuple[int, int]:
    r, c = data.cells[row]
    return int(r), int(c)
