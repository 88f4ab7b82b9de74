"""Short, readable names of features, for printing learned rules.

A rule over bare ids (``p12 and not p40``) says nothing to a person. A DSL program is named by
what it tests (``click = white_queen``, ``down(black_king) = empty``, ``scan up from click:
black_king before empty``, ``any rotation of (up(click) = black_king)``, ``either mirror of
(left(click) = red_token)``); a source feature by
the name its author gave it. Names are made unique (a repeated name gets its id appended), so
the printed rule stays unambiguous.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from twolip.errors import FeatureFileError
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AnySymmetry,
    AtActionCell,
    Both,
    CellIsValue,
    CountAlong,
    CountAround,
    EvenCount,
    LocalProgram,
    NearestOf,
    Pattern,
    Plain,
    Root,
    Shifted,
)
from twolip.features.library import Feature

MAX_NAME = 60
"""Longer source-feature names are cut (with an ellipsis) so a rule stays on a few lines."""


def _value(value: str | None) -> str:
    return "off-grid" if value is None else value


def _offset(dr: int, dc: int) -> str:
    """``(1, 0)`` -> ``down``, ``(-2, 1)`` -> ``up2-right``: rows grow downwards."""
    parts = []
    for step, neg, pos in ((dr, "up", "down"), (dc, "left", "right")):
        if step:
            word = pos if step > 0 else neg
            parts.append(word + (str(abs(step)) if abs(step) > 1 else ""))
    return "-".join(parts) or "here"


def _local(node: LocalProgram, subject: str) -> str:
    if isinstance(node, CellIsValue):
        return f"{subject} = {_value(node.value)}"
    if isinstance(node, CountAround):
        where = "beside" if node.beside else "around"
        return f"{node.count} {_value(node.value)} {where} {subject}"
    if isinstance(node, NearestOf):
        return f"{subject} = the {node.value} nearest the {node.anchor}"
    if isinstance(node, EvenCount):
        return f"an even number of {node.value}"
    if isinstance(node, CountAlong):
        many = "an even number of" if node.count is None else str(node.count)
        return f"{many} {node.value} {_offset(*node.direction)} from {subject}"
    if isinstance(node, Shifted):
        return _local(node.condition, f"{_offset(*node.direction)}({subject})")
    found = _condition_text(node.true_condition)
    stop = _condition_text(node.false_condition)
    return f"scan {_offset(*node.direction)} from {subject}: {found} before {stop}"


def _condition_text(node: LocalProgram) -> str:
    """A scanned condition, read at the scanning cell itself (``black_king``, ``down: empty``)."""
    if isinstance(node, CellIsValue):
        return _value(node.value)
    return "(" + _local(node, "cell") + ")"


def _plain_name(tree: Plain) -> str:
    if isinstance(tree, Pattern):
        return " and ".join(program_name(p) for p in tree.parts)
    if isinstance(tree, Both):
        second = program_name(tree.second)
        return f"{program_name(tree.first)} and {'not ' if tree.negated else ''}{second}"
    return program_name(tree)


def program_name(tree: Root) -> str:
    """The readable form of a DSL program's syntax tree."""
    if isinstance(tree, AnySymmetry):
        return f"any symmetry of ({_plain_name(tree.program)})"
    if isinstance(tree, AnyRotation | AnyMirror):
        kind = "any rotation of" if isinstance(tree, AnyRotation) else "either mirror of"
        return f"{kind} ({_plain_name(tree.program)})"
    if isinstance(tree, Both | Pattern):  # in parentheses: "not (a and b)" reads as it means
        return f"({_plain_name(tree)})"
    if isinstance(tree, AtActionCell):
        return _local(tree.local_program, "click")
    lp = tree.local_program
    if tree.value is None:
        return _local(lp, "nowhere")
    if isinstance(lp, CellIsValue) and lp.value == tree.value:
        return f"{tree.value} present"
    return _local(lp, tree.value)


def feature_name(feature: Feature, tokens: Sequence[str]) -> str:
    """A feature's readable name: a DSL program's short form, a source feature's own name."""
    if feature.kind == "dsl":
        try:
            return program_name(parse_program(feature.source, tokens).tree)
        except FeatureFileError:
            return feature.id
    name = " ".join(feature.name.split()) or feature.id
    return name if len(name) <= MAX_NAME else name[: MAX_NAME - 1] + "…"


def readable_names(features: Sequence[Feature], tokens: Sequence[str]) -> list[str]:
    """One unique readable name per feature (a repeated name gets ``[id]`` appended, and a name
    that still repeats, as one written to look like another's, its position: ``#k``)."""
    names = [feature_name(f, tokens) for f in features]
    repeated = Counter(names)
    names = [
        n if repeated[n] == 1 else f"{n} [{f.id}]" for n, f in zip(names, features, strict=True)
    ]
    taken: set[str] = set()
    unique = []
    for k, name in enumerate(names):
        while name in taken:
            name = f"{name} #{k}"
        taken.add(name)
        unique.append(name)
    return unique
