"""What the DSL's condition tests share: random grids of three tokens, and the check that
compiled programs agree with the reference interpreter at every cell of every grid."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.reference import evaluate_reference


def random_grids(seed: int, n: int) -> list[np.ndarray]:
    """``n`` grids of 1-8 by 1-8 cells, each cell one of codes 0-2 at random."""
    rng = np.random.default_rng(seed)
    return [
        rng.choice(3, size=(int(rng.integers(1, 9)), int(rng.integers(1, 9)))).astype(np.int8)
        for _ in range(n)
    ]


def assert_agrees_with_reference(
    texts: Sequence[str], tokens: tuple[str, ...], grids: Iterable[np.ndarray]
) -> None:
    """Every program of ``texts``, compiled together, holds at a cell of a grid exactly where
    the reference interpreter says it does."""
    programs = [parse_program(t, tokens) for t in texts]
    evaluator = ProgramEvaluator(programs, tokens)
    names = np.array(tokens, dtype=object)
    for codes in grids:
        masks = evaluator.masks(codes)
        for i, p in enumerate(programs):
            for r in range(codes.shape[0]):
                for c in range(codes.shape[1]):
                    want = evaluate_reference(p, names[codes], (r, c))
                    assert bool(masks[i, r, c]) == want, (p.text, r, c)
