"""From an LLM reply to proposals: parse, expand, dedupe, check for shortcuts, give verdicts.

Every concrete feature of a reply becomes a :class:`Proposal` with its verdict, kept or not,
so what was refused and why can be shown to the user and to the LLM. The pieces live in their
own modules: JSON and schema in :mod:`twolip.induction.reply_json`, templates in
:mod:`twolip.induction.templates`, the anti-shortcut rules in :mod:`twolip.features.shortcuts`
(constants, read from the code), :mod:`twolip.features.scan_order` (order) and
:mod:`twolip.features.board_moves` (the moved board), both judged by running the code. Sources
are never executed here; a ``judge`` passed in may run them in the sandbox.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from twolip.errors import SourceParseError
from twolip.features.library import Feature, source_log_prior
from twolip.features.shortcuts import (
    SHORTCUT_RULES,
    ShortcutFlag,
    check_shortcuts,
    shortcut_rules_text,
)
from twolip.features.source_parse import parse_source
from twolip.induction.reply_json import FeatureSpec, ReplyError, extract_json, parse_reply
from twolip.induction.templates import (
    K_VALUES,
    MAX_EXPANSIONS_PER_TEMPLATE,
    MAX_FEATURES_PER_REPLY,
    PLACEHOLDERS,
    Expansion,
    expand_all,
    expand_template,
)

Judge = Callable[[Sequence[str]], Sequence[ShortcutFlag | None]]
"""Behavioural shortcut evidence for sources, one flag or None each (a BehaviourJudge.judge)."""

ProposalStatus = Literal["kept", "flagged", "rejected-shortcut", "duplicate"]


@dataclass(frozen=True)
class Proposal:
    """One concrete feature from a reply with its verdict: ``kept`` and ``flagged`` (shortcut
    flags, kept because rejection is off) go to the library; the others do not."""

    feature: Feature
    template_id: str
    bindings: tuple[tuple[str, str], ...]
    shortcuts: tuple[ShortcutFlag, ...]
    status: ProposalStatus
    reason: str = ""

    @property
    def usable(self) -> bool:
        return self.status in ("kept", "flagged")

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.feature.id,
            "name": self.feature.name,
            "template_id": self.template_id,
            "status": self.status,
            "reason": self.reason,
            "shortcuts": [str(f) for f in self.shortcuts],
            "source": self.feature.source,
        }


@dataclass
class ReadReply:
    """A reply turned into proposals, plus notes on what was cut or refused."""

    specs: list[FeatureSpec]
    proposals: list[Proposal]
    notes: list[str] = field(default_factory=list)

    @property
    def features(self) -> list[Feature]:
        return [p.feature for p in self.proposals if p.usable]


def source_key(source: str) -> str:
    """A key equal for sources that differ only in layout, comments or the function's name."""
    try:  # the guarded parse: a tree too deep for ast.dump is refused here, not crashed on
        tree = parse_source(source)
    except SourceParseError:
        return source.strip()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            node.name = "f"
            if node.body and isinstance(node.body[0], ast.Expr):
                first = node.body[0].value
                if isinstance(first, ast.Constant) and isinstance(first.value, str):
                    node.body = node.body[1:] or [ast.Pass()]
    return ast.dump(tree)


def read_reply(
    text: str,
    tokens: Sequence[str],
    *,
    origin: str,
    id_prefix: str,
    taken_ids: Iterable[str] = (),
    existing_sources: Iterable[str] = (),
    reject_shortcuts: bool = True,
    per_template: int = MAX_EXPANSIONS_PER_TEMPLATE,
    total: int = MAX_FEATURES_PER_REPLY,
    rng: np.random.Generator | None = None,
    judge: Judge | None = None,
) -> ReadReply:
    """Parse, expand, dedupe and shortcut-check a reply; ReplyError when it is unusable.

    Ids are ``<id_prefix><n>``, fresh against ``taken_ids``; a source equal to one in
    ``existing_sources`` (or earlier in the reply) is a ``duplicate``. ``judge`` adds the
    behavioural evidence (the scan-order check) to the constant rules; without it only the
    constant rules apply.
    """
    specs = parse_reply(text)
    expansions, notes = expand_all(specs, tokens, per_template=per_template, total=total, rng=rng)
    taken = set(taken_ids)
    seen = {source_key(s) for s in existing_sources}
    staged: list[tuple[Feature, Expansion, bool]] = []
    n = 0
    for e in expansions:
        n += 1
        while f"{id_prefix}{n}" in taken:
            n += 1
        fid = f"{id_prefix}{n}"
        taken.add(fid)
        feature = Feature(
            id=fid,
            name=e.name,
            kind="source",
            source=e.source,
            description=e.spec.description,
            origin=origin,
            log_prior=source_log_prior(e.source),
        )
        key = source_key(e.source)
        staged.append((feature, e, key in seen))
        seen.add(key)
    fresh = [f.source for f, _, dup in staged if not dup]
    static = {src: check_shortcuts(src) for src in fresh}
    unflagged = [src for src in fresh if not static[src]]
    judged = dict(zip(unflagged, judge(unflagged), strict=True)) if judge and unflagged else {}
    proposals: list[Proposal] = []
    for feature, e, duplicate in staged:
        if duplicate:
            proposals.append(
                Proposal(feature, e.spec.id, e.bindings, (), "duplicate", "same code as another")
            )
            continue
        evidence = judged.get(feature.source)
        flags = static[feature.source] + ((evidence,) if evidence is not None else ())
        if flags and reject_shortcuts:
            status: ProposalStatus = "rejected-shortcut"
            reason = "; ".join(str(f) for f in flags)
        elif flags:
            status, reason = "flagged", "; ".join(str(f) for f in flags)
            note = f"[shortcut flags: {reason}]"
            feature = replace(feature, description=f"{feature.description} {note}".strip())
        else:
            status, reason = "kept", ""
        proposals.append(Proposal(feature, e.spec.id, e.bindings, flags, status, reason))
    duplicates = sum(p.status == "duplicate" for p in proposals)
    if duplicates:
        notes.append(f"{duplicates} feature(s) dropped as duplicates of earlier code")
    rejected = [p for p in proposals if p.status == "rejected-shortcut"]
    if rejected:
        by_template: dict[str, str] = {}
        for p in rejected:
            by_template.setdefault(p.template_id, p.reason)
        listed = "; ".join(f"{k}: {v}" for k, v in list(by_template.items())[:8])
        notes.append(f"{len(rejected)} feature(s) rejected by the anti-shortcut rules ({listed})")
    return ReadReply(specs, proposals, notes)


__all__ = [
    "K_VALUES",
    "MAX_EXPANSIONS_PER_TEMPLATE",
    "MAX_FEATURES_PER_REPLY",
    "PLACEHOLDERS",
    "SHORTCUT_RULES",
    "Expansion",
    "FeatureSpec",
    "Judge",
    "Proposal",
    "ReadReply",
    "ReplyError",
    "ShortcutFlag",
    "check_shortcuts",
    "expand_all",
    "expand_template",
    "extract_json",
    "parse_reply",
    "read_reply",
    "shortcut_rules_text",
    "source_key",
]
