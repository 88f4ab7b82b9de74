"""Feature templates: placeholders in a source, expanded into one concrete feature per value.

A source may use ``${TOKEN}``, ``${TOKEN_A}``, ``${TOKEN_B}`` (the game's tokens), ``${DIR}``
(the 8 directions) and ``${K}`` (small integers); each combination of values becomes one
feature named ``name[token=empty,dir=up]``. Caps bound the expansions of one template and of
one reply, so a template cannot flood the library.
"""

from __future__ import annotations

import functools
import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from twolip.llm.views import DIRECTIONS

if TYPE_CHECKING:
    from twolip.induction.reply_json import FeatureSpec

K_VALUES: tuple[int, ...] = (1, 2, 3, 4, 5)
PLACEHOLDERS: tuple[str, ...] = ("TOKEN", "TOKEN_A", "TOKEN_B", "DIR", "K")
"""Template placeholders, written ``${NAME}``: TOKEN, TOKEN_A, TOKEN_B range over the game's
tokens (as quoted string literals; TOKEN_A and TOKEN_B are never the same token), DIR over the
8 directions (as a tuple literal ``(dr, dc)``), K over :data:`K_VALUES`."""
MAX_EXPANSIONS_PER_TEMPLATE = 64
MAX_FEATURES_PER_REPLY = 400

_PLACEHOLDER = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")
_QUOTED = re.compile(r"""(['"])\$\{(TOKEN(?:_A|_B)?)\}\1""")
_BARE = re.compile(r"\$(TOKEN_A|TOKEN_B|TOKEN|DIR|K)\b")


def unknown_placeholders(source: str) -> list[str]:
    """Placeholders ``${NAME}`` in ``source`` that are not in :data:`PLACEHOLDERS`, sorted."""
    return sorted(set(_PLACEHOLDER.findall(source)) - set(PLACEHOLDERS))


@dataclass(frozen=True)
class Expansion:
    """One concrete feature from a template: the values it bound, e.g. (("token", "empty"),)."""

    spec: FeatureSpec
    name: str
    source: str
    bindings: tuple[tuple[str, str], ...] = ()


def normalize_placeholders(source: str) -> str:
    """``'${TOKEN}'`` and ``$TOKEN`` -> ``${TOKEN}`` (the placeholder already is a literal)."""
    return _BARE.sub(r"${\1}", _QUOTED.sub(r"${\2}", source))


def placeholders_in(source: str) -> list[str]:
    """Known placeholders of a (normalized) source, in :data:`PLACEHOLDERS` order."""
    used = set(_PLACEHOLDER.findall(source))
    return [p for p in PLACEHOLDERS if p in used]


def _values(placeholder: str, tokens: Sequence[str]) -> list[tuple[str, str]]:
    """(label, literal) pairs a placeholder ranges over."""
    if placeholder.startswith("TOKEN"):
        return [(tok, repr(tok)) for tok in tokens]
    if placeholder == "DIR":
        return [(name, f"({dr}, {dc})") for name, dr, dc in DIRECTIONS]
    return [(str(k), str(k)) for k in K_VALUES]


def _literal(values: dict[str, str], match: re.Match[str]) -> str:
    return values[match.group(1)]


def expand_template(
    spec: FeatureSpec,
    tokens: Sequence[str],
    *,
    cap: int = MAX_EXPANSIONS_PER_TEMPLATE,
    rng: np.random.Generator | None = None,
) -> tuple[list[Expansion], str | None]:
    """The concrete features of one template, named ``name[token=empty,dir=up]``, and a note
    when the cap cut them: then ``cap`` combinations are sampled with ``rng`` (the first ``cap``
    without one), kept in enumeration order."""
    source = normalize_placeholders(spec.source)
    used = placeholders_in(source)
    if not used:
        return [Expansion(spec, spec.name, source)], None
    combos = [
        combo
        for combo in itertools.product(*(_values(p, tokens) for p in used))
        if not (
            "TOKEN_A" in used
            and "TOKEN_B" in used
            and combo[used.index("TOKEN_A")][0] == combo[used.index("TOKEN_B")][0]
        )
    ]
    note = None
    if len(combos) > cap:
        if rng is None:
            keep = list(range(cap))
        else:
            keep = sorted(int(i) for i in rng.choice(len(combos), size=cap, replace=False))
        note = (
            f"{spec.id}: {len(combos)} combinations of {', '.join(used)}, more than the cap of "
            f"{cap}; {cap} {'sampled' if rng is not None else 'kept'}"
        )
        combos = [combos[i] for i in keep]
    out = []
    for combo in combos:
        values = {p: literal for p, (_, literal) in zip(used, combo, strict=True)}
        concrete = _PLACEHOLDER.sub(functools.partial(_literal, values), source)
        bindings = tuple((p.lower(), label) for p, (label, _) in zip(used, combo, strict=True))
        label = ",".join(f"{k}={v}" for k, v in bindings)
        out.append(Expansion(spec, f"{spec.name}[{label}]", concrete, bindings))
    return out, note


def expand_all(
    specs: Sequence[FeatureSpec],
    tokens: Sequence[str],
    *,
    per_template: int = MAX_EXPANSIONS_PER_TEMPLATE,
    total: int = MAX_FEATURES_PER_REPLY,
    rng: np.random.Generator | None = None,
) -> tuple[list[Expansion], list[str]]:
    """Every template expanded; beyond ``total`` features, expansions are taken round-robin
    over the templates (so each template keeps some), in reply order."""
    per: list[list[Expansion]] = []
    notes: list[str] = []
    for spec in specs:
        expansions, note = expand_template(spec, tokens, cap=per_template, rng=rng)
        per.append(expansions)
        if note:
            notes.append(note)
    count = sum(len(e) for e in per)
    if count <= total:
        return [e for group in per for e in group], notes
    quota = [0] * len(per)
    left = total
    for depth in itertools.count():
        if left == 0:
            break
        for i, group in enumerate(per):
            if left and depth < len(group):
                quota[i] += 1
                left -= 1
    notes.append(
        f"the reply expands to {count} features, more than the cap of {total}; kept {total} "
        "(taken round-robin over the templates)"
    )
    return [e for group, q in zip(per, quota, strict=True) for e in group[:q]], notes
