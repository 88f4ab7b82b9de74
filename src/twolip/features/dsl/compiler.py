"""Compiling DSL programs into one mask plan evaluated at every cell of a state at once.

Each distinct local program (across all programs) becomes one slot computed once per state, so
shared subprograms cost nothing extra; the numpy kernel is :mod:`twolip.features.dsl.kernel`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.errors import FeatureFileError
from twolip.features.dsl.kernel import (
    CellGroup,
    CountGroup,
    Group,
    LineGroup,
    MaskPlan,
    NearestGroup,
    ParityGroup,
    ScanGroup,
    ShiftGroup,
)
from twolip.features.dsl.syntax import (
    AtActionCell,
    AtCellWithValue,
    BaseRoot,
    CellIsValue,
    CountAlong,
    CountAround,
    EvenCount,
    LocalProgram,
    NearestOf,
    Program,
    Scanning,
    Shifted,
    Value,
    disjunctive_form,
    value_list,
    values_of,
)


class ProgramEvaluator:
    """Evaluates a fixed list of programs at every cell of a state, vectorized.

    Each distinct local program (across all programs) is one plane computed once per state, so
    shared subprograms cost nothing extra; see :mod:`twolip.features.dsl.kernel`. An
    ``any_rotation`` or ``any_mirror`` program is the union of its turned or mirrored programs
    (and a ``both`` the conjunction of its two, the second negated in ``both(P, not Q)``), each
    base program compiled like the rest.
    """

    def __init__(self, programs: Sequence[Program], tokens: Sequence[str]) -> None:
        self.programs = tuple(programs)
        self.tokens = tuple(tokens)
        values = value_list(self.tokens)
        code = {v: i for i, v in enumerate(values)}  # None -> len(tokens), the off-grid code
        bases: list[BaseRoot] = []
        direct: list[tuple[int, int]] = []  # (program, its row among the compiled ones)
        # By shape (union size, conjunction size): (program, its rows, one list per image, and
        # which of those rows are negated).
        unions: dict[tuple[int, int], list[tuple[int, list[list[int]], list[list[bool]]]]] = {}
        for i, p in enumerate(self.programs):
            form = disjunctive_form(p.tree)
            if form == (((p.tree, True),),):
                direct.append((i, len(bases)))
                bases.append(form[0][0][0])
                continue
            rows, negated = [], []
            for conjunction in form:
                rows.append(list(range(len(bases), len(bases) + len(conjunction))))
                negated.append([not holds for _, holds in conjunction])
                bases.extend(base for base, _ in conjunction)
            unions.setdefault((len(form), len(form[0])), []).append((i, rows, negated))
        self._direct = np.array([i for i, _ in direct], dtype=np.intp)
        self._direct_rows = np.array([r for _, r in direct], dtype=np.intp)
        self._unions = [
            (
                np.array([i for i, _, _ in members], dtype=np.intp),
                np.array([rows for _, rows, _ in members], dtype=np.intp),
                np.array([neg for _, _, neg in members], dtype=np.bool_)[..., None, None],
            )
            for _, members in sorted(unions.items())
        ]
        try:
            self._plan = _compile(bases, code, len(self.tokens))
        except KeyError:  # a value outside the tokens: name the first program that uses one
            for p in self.programs:
                for node in values_of(p.tree):
                    if node not in code:
                        raise FeatureFileError(
                            f"program {p.text!r} uses value {node!r}, not one of the tokens "
                            f"{', '.join(self.tokens)}"
                        ) from None
            raise

    def masks(self, codes: npt.NDArray[np.integer]) -> npt.NDArray[np.bool_]:
        """Boolean ``(n_programs, H, W)``: program ``i`` for the click at each cell of ``codes``."""
        planes = self._plan.masks(codes)
        if not self._unions:
            return planes
        out = np.empty((len(self.programs), *planes.shape[1:]), dtype=np.bool_)
        out[self._direct] = planes[self._direct_rows]
        for programs, rows, negated in self._unions:  # one array operation per shape
            if rows.shape[2] == 1:  # only a both's second program is ever negated
                out[programs] = planes[rows[:, :, 0]].any(axis=1)
            else:
                signed = planes[rows] ^ negated if negated.any() else planes[rows]
                conjunctions = np.logical_and.reduce(signed, axis=2)
                out[programs] = np.logical_or.reduce(conjunctions, axis=1)
        return out


@dataclass
class _Slot:
    node: LocalProgram
    level: int
    need: tuple[int, int]
    none_value: bool
    children: tuple[int, ...]


def _compile(programs: Sequence[BaseRoot], code: dict[Value, int], n_tokens: int) -> MaskPlan:
    """Intern every local program, then lay slots out in groups of one level, kind and direction."""
    slots: list[_Slot] = []
    ids: dict[LocalProgram, int] = {}

    def intern(node: LocalProgram) -> int:
        found = ids.get(node)
        if found is not None:
            return found
        if isinstance(node, CellIsValue):
            slot = _Slot(node, 0, (0, 0), node.value is None, ())
        elif isinstance(node, CountAround | NearestOf | EvenCount | CountAlong):
            need = (1, 1) if isinstance(node, CountAround) else (0, 0)
            slot = _Slot(node, 0, need, False, ())
        else:
            dr, dc = abs(node.direction[0]), abs(node.direction[1])
            if isinstance(node, Shifted):
                kids: tuple[int, ...] = (intern(node.condition),)
            else:
                kids = (intern(node.true_condition), intern(node.false_condition))
            level = 1 + max(slots[k].level for k in kids)
            need = (
                dr + max(slots[k].need[0] for k in kids),
                dc + max(slots[k].need[1] for k in kids),
            )
            # shifted(None) stays None; scanning from None is False
            none_value = slots[kids[0]].none_value if isinstance(node, Shifted) else False
            slot = _Slot(node, level, need, none_value, kids)
        ids[node] = len(slots)
        slots.append(slot)
        return ids[node]

    roots = [intern(p.local_program) for p in programs]

    def group_key(i: int) -> tuple[int, int, tuple[int, int]]:
        node = slots[i].node
        if isinstance(node, CellIsValue):
            return (0, 0, (0, 0))
        if isinstance(node, CountAlong):
            return (0, 6, node.direction)
        if isinstance(node, CountAround):
            return (0, 7 if node.beside else 3, (0, 0))
        if isinstance(node, NearestOf | EvenCount):
            return (0, 4 if isinstance(node, NearestOf) else 5, (0, 0))
        return (slots[i].level, 1 if isinstance(node, Shifted) else 2, node.direction)

    order = sorted(range(len(slots)), key=lambda i: (group_key(i), i))
    new_id = np.empty(len(slots), dtype=np.intp)
    new_id[order] = np.arange(len(slots))

    groups: list[Group] = []
    start = 0
    while start < len(order):
        key = group_key(order[start])
        stop = start
        while stop < len(order) and group_key(order[stop]) == key:
            stop += 1
        members = [slots[i] for i in order[start:stop]]
        first = members[0].node
        if isinstance(first, CellIsValue):
            codes = [code[m.node.value] for m in members if isinstance(m.node, CellIsValue)]
            groups.append(CellGroup(start, stop, np.array(codes, dtype=np.int16)))
        elif isinstance(first, CountAround):
            nodes = [m.node for m in members if isinstance(m.node, CountAround)]
            groups.append(
                CountGroup(
                    start,
                    stop,
                    np.array([code[n.value] for n in nodes], dtype=np.int16),
                    np.array([n.count for n in nodes], dtype=np.int16),
                    first.beside,
                )
            )
        elif isinstance(first, NearestOf):
            near = [m.node for m in members if isinstance(m.node, NearestOf)]
            groups.append(
                NearestGroup(
                    start,
                    stop,
                    np.array([code[n.value] for n in near], dtype=np.int16),
                    np.array([code[n.anchor] for n in near], dtype=np.int16),
                )
            )
        elif isinstance(first, CountAlong):
            lines = [m.node for m in members if isinstance(m.node, CountAlong)]
            groups.append(
                LineGroup(
                    start,
                    stop,
                    first.direction,
                    np.array([code[n.value] for n in lines], dtype=np.int16),
                    np.array([-1 if n.count is None else n.count for n in lines], dtype=np.int16),
                )
            )
        elif isinstance(first, EvenCount):
            even = [m.node for m in members if isinstance(m.node, EvenCount)]
            groups.append(
                ParityGroup(start, stop, np.array([code[n.value] for n in even], dtype=np.int16))
            )
        elif isinstance(first, Shifted):
            kids = new_id[[m.children[0] for m in members]]
            groups.append(ShiftGroup(start, stop, first.direction, kids))
        else:
            assert isinstance(first, Scanning)
            t = new_id[[m.children[0] for m in members]]
            f = new_id[[m.children[1] for m in members]]
            groups.append(ScanGroup(start, stop, first.direction, t, f))
        start = stop

    is_action = [isinstance(p, AtActionCell) for p in programs]
    act = [i for i, a in enumerate(is_action) if a]
    cell = [i for i, a in enumerate(is_action) if not a]
    cell_codes = []
    for i in cell:
        tree = programs[i]
        assert isinstance(tree, AtCellWithValue)
        cell_codes.append(code[tree.value])
    root_ids = new_id[roots] if roots else np.zeros(0, dtype=np.intp)
    margin = (
        max((slots[r].need[0] for r in roots), default=0),
        max((slots[r].need[1] for r in roots), default=0),
    )
    none_values = np.zeros(len(slots), dtype=bool)
    none_values[new_id] = [s.none_value for s in slots]
    return MaskPlan(
        n_tokens=n_tokens,
        n_programs=len(programs),
        n_slots=len(slots),
        margin=margin,
        groups=tuple(groups),
        action_programs=np.array(act, dtype=np.intp),
        action_slots=root_ids[act] if act else np.zeros(0, dtype=np.intp),
        cell_programs=np.array(cell, dtype=np.intp),
        cell_codes=np.array(cell_codes, dtype=np.intp),
        cell_slots=root_ids[cell] if cell else np.zeros(0, dtype=np.intp),
        none_values=none_values,
    )
