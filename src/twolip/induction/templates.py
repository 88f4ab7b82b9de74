"""Feature templates: placeholders in a source, expanded into one concrete feature per value.

A source may use ``${TOKEN}``, ``${TOKEN_A}``, ``${TOKEN_B}`` (the game's tokens), ``${DIR}``
(the 8 directions) and ``${K}`` (small integers); each combination of values becomes one
feature named ``name[token=empty,dir=up]``. Caps bound the expansions of one template and of
one reply, so a template cannot flood the library.
"""

from __future__ import annotations

import functools
import itertools
import math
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


Value = tuple[str, str]


def _digits(used: Sequence[str], tokens: Sequence[str]) -> list[list[tuple[Value, ...]]]:
    """The combinations of ``used`` as mixed-radix digits, in ``itertools.product`` order:
    TOKEN_A and TOKEN_B (adjacent in :data:`PLACEHOLDERS`) form one digit of distinct pairs.
    Counting and picking combinations by index never builds the whole product (Chase's five
    placeholders have 25,920; a reply of thousands of such templates would take minutes)."""
    digits: list[list[tuple[Value, ...]]] = []
    for p in used:
        values = _values(p, tokens)
        if p == "TOKEN_B" and "TOKEN_A" in used:
            digits[-1] = [(a, b) for (a,) in digits[-1] for b in values if b[0] != a[0]]
        else:
            digits.append([(v,) for v in values])
    return digits


def _combination(digits: Sequence[Sequence[tuple[Value, ...]]], index: int) -> tuple[Value, ...]:
    """The ``index``-th combination (the last digit varies fastest, as in itertools.product)."""
    picked: list[tuple[Value, ...]] = []
    for digit in reversed(digits):
        index, k = divmod(index, len(digit))
        picked.append(digit[k])
    return tuple(v for part in reversed(picked) for v in part)


def count_expansions(spec: FeatureSpec, tokens: Sequence[str]) -> int:
    """How many concrete features a template stands for, before any cap (1 without
    placeholders)."""
    return math.prod(
        len(d) for d in _digits(placeholders_in(normalize_placeholders(spec.source)), tokens)
    )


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
    digits = _digits(used, tokens)
    total = math.prod(len(d) for d in digits)
    keep: Sequence[int] = range(total)
    note = None
    if total > cap:
        if rng is None:
            keep = range(cap)
        else:
            keep = sorted(int(i) for i in rng.choice(total, size=cap, replace=False))
        note = (
            f"{spec.id}: {total} combinations of {', '.join(used)}, more than the cap of "
            f"{cap}; {cap} {'sampled' if rng is not None else 'kept'}"
        )
    combos = [_combination(digits, i) for i in keep]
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
    # Every template yields at least one feature and the round-robin serves templates in
    # reply order, so those after the first ``total`` can add nothing: they are only counted.
    for spec in specs[:total]:
        expansions, note = expand_template(spec, tokens, cap=per_template, rng=rng)
        per.append(expansions)
        if note:
            notes.append(note)
    beyond = specs[total:]
    count = sum(len(e) for e in per)
    count += sum(min(count_expansions(spec, tokens), per_template) for spec in beyond)
    if beyond:
        notes.append(
            f"{len(beyond)} templates after the first {total} were not expanded (each of the "
            f"first {total} already gives one of the {total} features a reply may add)"
        )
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
