"""The DSL's syntax trees and the canonical program text they print as.

Values are a task's tokens plus None, which matches out-of-bounds cells.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from twolip.errors import InvalidSettingsError

Value = str | None
Direction = tuple[int, int]


@dataclass(frozen=True, slots=True)
class CellIsValue:
    value: Value


@dataclass(frozen=True, slots=True)
class Shifted:
    direction: Direction
    condition: Condition


@dataclass(frozen=True, slots=True)
class Scanning:
    direction: Direction
    true_condition: LocalProgram
    false_condition: LocalProgram


@dataclass(frozen=True, slots=True)
class AtCellWithValue:
    value: Value
    local_program: LocalProgram


@dataclass(frozen=True, slots=True)
class AtActionCell:
    local_program: LocalProgram


Condition = CellIsValue | Scanning
LocalProgram = CellIsValue | Scanning | Shifted
Root = AtCellWithValue | AtActionCell


@dataclass(frozen=True)
class Program:
    """One DSL program: canonical text, PCFG log prior and syntax tree."""

    text: str
    log_prior: float
    tree: Root

    def __str__(self) -> str:
        return self.text


def clicked_cell_test(tree: Root) -> CellIsValue | None:
    """The test of ``at_action_cell(cell_is_value(v))`` (what the clicked cell holds), or None
    for any other program."""
    if isinstance(tree, AtActionCell) and isinstance(tree.local_program, CellIsValue):
        return tree.local_program
    return None


def format_value(value: Value) -> str:
    return "None" if value is None else repr(value)


def format_tree(node: Root | LocalProgram) -> str:
    if isinstance(node, CellIsValue):
        return f"cell_is_value({format_value(node.value)})"
    if isinstance(node, Shifted):
        return f"shifted({node.direction}, {format_tree(node.condition)})"
    if isinstance(node, Scanning):
        t, f = format_tree(node.true_condition), format_tree(node.false_condition)
        return f"scanning({node.direction}, {t}, {f})"
    if isinstance(node, AtCellWithValue):
        return f"at_cell_with_value({format_value(node.value)}, {format_tree(node.local_program)})"
    return f"at_action_cell({format_tree(node.local_program)})"


def value_list(tokens: Sequence[str]) -> tuple[Value, ...]:
    """The grammar's VALUE list: ``tokens`` in order, then None."""
    toks = tuple(tokens)
    if not toks or any(not isinstance(t, str) for t in toks) or len(set(toks)) != len(toks):
        raise InvalidSettingsError(f"tokens must be distinct strings (at least one), got {toks!r}")
    return (*toks, None)


def values_of(tree: Root | LocalProgram) -> Iterator[Value]:
    if isinstance(tree, CellIsValue | AtCellWithValue):
        yield tree.value
    if isinstance(tree, AtCellWithValue | AtActionCell):
        yield from values_of(tree.local_program)
    elif isinstance(tree, Shifted):
        yield from values_of(tree.condition)
    elif isinstance(tree, Scanning):
        yield from values_of(tree.true_condition)
        yield from values_of(tree.false_condition)
