"""A plain interpreter of DSL programs for one (state, click): the semantics, line by line.

Slow on purpose; the tests and the benchmark hold the compiled evaluator against it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.features.dsl.kernel import SCAN_TIMEOUT
from twolip.features.dsl.syntax import (
    AtActionCell,
    BaseRoot,
    CellIsValue,
    CountAlong,
    CountAround,
    EvenCount,
    LocalProgram,
    NearestOf,
    Program,
    Shifted,
    disjunctive_form,
)


def evaluate_reference(program: Program, grid: Any, action: tuple[int, int]) -> bool:
    """Plain interpreter for one (state, click), mirroring the original primitives line by line.

    ``grid`` holds token strings. Slow; the tests and the benchmark compare
    :class:`ProgramEvaluator` against it.
    """
    obs = np.asarray(grid, dtype=object)
    return any(
        all(_ref_root(t, obs, action) == holds for t, holds in conjunction)
        for conjunction in disjunctive_form(program.tree)
    )


def _ref_root(tree: BaseRoot, obs: npt.NDArray[Any], action: tuple[int, int]) -> bool:
    if isinstance(tree, AtActionCell):
        return _ref_local(tree.local_program, (int(action[0]), int(action[1])), obs)
    cell: tuple[int, int] | None = None
    if tree.value is not None:
        matches = np.argwhere(obs == tree.value)
        if len(matches):
            cell = (int(matches[0][0]), int(matches[0][1]))
    return _ref_local(tree.local_program, cell, obs)


def _out_of_bounds(cell: tuple[int, int], shape: tuple[int, ...]) -> bool:
    return cell[0] < 0 or cell[1] < 0 or cell[0] >= shape[0] or cell[1] >= shape[1]


def _value_at(cell: tuple[int, int], obs: npt.NDArray[Any]) -> Any:
    return None if _out_of_bounds(cell, obs.shape) else obs[cell]


def _ref_local(node: LocalProgram, cell: tuple[int, int] | None, obs: npt.NDArray[Any]) -> bool:
    if isinstance(node, CellIsValue):
        focus = None if cell is None else _value_at(cell, obs)
        return bool(focus == node.value)
    if isinstance(node, Shifted):
        dr, dc = node.direction
        return _ref_local(
            node.condition, None if cell is None else (cell[0] + dr, cell[1] + dc), obs
        )
    if isinstance(node, EvenCount):
        return int((obs == node.value).sum()) % 2 == 0
    if cell is None:
        return False
    if isinstance(node, CountAround):
        offsets = [(r, c) for r in (-1, 0, 1) for c in (-1, 0, 1) if r or c]
        if node.beside:
            offsets = [(r, c) for r, c in offsets if not (r and c)]
        near = [(cell[0] + r, cell[1] + c) for r, c in offsets]
        return sum(_value_at(n, obs) == node.value for n in near) == node.count
    if isinstance(node, CountAlong):
        dr, dc = node.direction
        far = 2 * (sum(obs.shape) + abs(cell[0]) + abs(cell[1]))  # past it the line is off the grid
        beyond = [(cell[0] + k * dr, cell[1] + k * dc) for k in range(1, far)]
        count = sum(_value_at(b, obs) == node.value for b in beyond)
        return count % 2 == 0 if node.count is None else count == node.count
    if isinstance(node, NearestOf):
        anchors = np.argwhere(obs == node.anchor)
        if _value_at(cell, obs) != node.value or not len(anchors):
            return False
        ar, ac = (int(x) for x in anchors[0])
        best = min(abs(int(r) - ar) + abs(int(c) - ac) for r, c in np.argwhere(obs == node.value))
        return abs(cell[0] - ar) + abs(cell[1] - ac) == best
    dr, dc = node.direction
    for _ in range(SCAN_TIMEOUT):
        cell = (cell[0] + dr, cell[1] + dc)
        if _ref_local(node.true_condition, cell, obs):
            return True
        if _ref_local(node.false_condition, cell, obs):
            return False
        if _out_of_bounds(cell, obs.shape):
            return False
    return False
