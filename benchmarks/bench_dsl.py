"""Benchmark the oracle DSL: enumeration, vectorized masks vs the per-(state, click) interpreter.

    .venv/bin/python benchmarks/bench_dsl.py [--programs 2000] [--states 20] [--size 20]

For each token set it enumerates the programs, evaluates them on ``--states`` random grids (and the
real canonical layouts when ../shared/ggg is present) with :class:`ProgramEvaluator`, and times
:func:`evaluate_reference` (all programs) on ``--ref-cells`` sampled (state, cell) pairs, checking
that both agree there; its per-state time is extrapolated from the per-cell time. The rotation
and mirror families (``any_rotation`` / ``any_mirror`` unions of the first 1000 programs) and the
corner family (``any_rotation(both(...))``) are timed the same way on the random grids.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from twolip.features.dsl.compiler import ProgramEvaluator
from twolip.features.dsl.families import family_programs
from twolip.features.dsl.grammar import enumerate_programs
from twolip.features.dsl.reference import evaluate_reference
from twolip.features.dsl.syntax import Program
from twolip.games import get_game

LAYOUTS = Path(__file__).resolve().parents[2] / "shared" / "ggg" / "layouts"


def random_grids(rng: np.random.Generator, n_tokens: int, n: int, size: int) -> list[np.ndarray]:
    """Grids mostly of code 0 (empty), so that scans travel, with a few of every other token."""
    grids = []
    for _ in range(n):
        codes = rng.integers(1, n_tokens, size=(size, size)).astype(np.int8)
        codes[rng.random((size, size)) < 0.7] = 0
        grids.append(codes)
    return grids


def real_grids(task: str, tokens: tuple[str, ...]) -> list[np.ndarray]:
    path = LAYOUTS / f"{task}.json"
    if not path.exists():
        return []
    index = {t: i for i, t in enumerate(tokens)}
    out = []
    for inst in json.loads(path.read_text()):
        try:
            out.append(np.array([[index[t] for t in row] for row in inst["grid"]], dtype=np.int8))
        except KeyError:  # a token outside the original VALUE list (CheckmateTactic)
            continue
    return out


def bench(
    label: str,
    programs: list[Program],
    tokens: tuple[str, ...],
    grids: list[np.ndarray],
    ref_cells: int,
    rng: np.random.Generator,
) -> None:
    t0 = time.perf_counter()
    evaluator = ProgramEvaluator(programs, tokens)
    t_compile = time.perf_counter() - t0
    evaluator.masks(grids[0])  # warm-up
    t_fast = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for codes in grids:
            evaluator.masks(codes)
        t_fast = min(t_fast, (time.perf_counter() - t0) / len(grids))

    # The reference is far too slow for every cell: time it on sampled (state, cell) pairs.
    picks = [
        (int(k), int(rng.integers(grids[k].shape[0])), int(rng.integers(grids[k].shape[1])))
        for k in rng.integers(len(grids), size=ref_cells)
    ]
    token_grids = [np.array(tokens, dtype=object)[g] for g in grids]
    masks = [evaluator.masks(g) for g in grids]
    t0 = time.perf_counter()
    for k, r, c in picks:
        for i, p in enumerate(programs):
            if evaluate_reference(p, token_grids[k], (r, c)) != masks[k][i, r, c]:
                raise SystemExit(f"{label}: mismatch on {p.text} at state {k}, cell {(r, c)}")
    t_cell = (time.perf_counter() - t0) / ref_cells
    cells = float(np.mean([g.size for g in grids]))
    t_ref = t_cell * cells
    print(
        f"  {label:<20} {len(grids):>3} states, {cells:4.0f} cells/state | compile "
        f"{t_compile * 1e3:5.1f} ms | masks {t_fast * 1e3:6.2f} ms/state | reference "
        f"{t_cell * 1e3:5.1f} ms/cell = {t_ref:6.2f} s/state | speedup {t_ref / t_fast:6.0f}x"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--programs", type=int, default=2000)
    ap.add_argument("--states", type=int, default=20, help="K states timed with masks")
    ap.add_argument(
        "--ref-cells", type=int, default=30, help="(state, cell) pairs for the reference"
    )
    ap.add_argument("--size", type=int, default=20, help="side of the random grids")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    for task in ("TwoPileNim", "StopTheFall", "Chase"):
        tokens = get_game(task).dsl_tokens
        t0 = time.perf_counter()
        programs = enumerate_programs(tokens, args.programs)
        t_enum = time.perf_counter() - t0
        n_scan = sum("scanning" in p.text for p in programs)
        print(
            f"{task}: {len(tokens) + 1} values, enumerated {len(programs)} programs in "
            f"{t_enum * 1e3:.0f} ms ({n_scan} with scanning; last prior "
            f"{programs[-1].log_prior:.2f})"
        )
        grids = random_grids(rng, len(tokens), args.states, args.size)
        bench(f"random {args.size}x{args.size}", programs, tokens, grids, args.ref_cells, rng)
        symmetric = family_programs(["rotations", "mirrors"], tokens)
        bench(f"{len(symmetric)} turned/mirrored", symmetric, tokens, grids, args.ref_cells, rng)
        corners = family_programs(["corners"], tokens)
        bench(f"{len(corners)} corner tests", corners, tokens, grids, args.ref_cells, rng)
        real = real_grids(task, tokens)
        if real:
            bench("canonical layouts", programs, tokens, real, args.ref_cells, rng)


if __name__ == "__main__":
    main()
