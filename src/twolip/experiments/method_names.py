"""The names of the sweep methods: one per method, the same on the command line, in the
library and in records, and the aliases read as them."""

from __future__ import annotations

METHOD_ALIASES = {
    "twolip-guided": "guided",
    "oracle-dsl": "dsl",
    "twolip-transfer": "transfer",
    "twolip-llm": "llm",
}
"""Aliases of the built-in methods, read wherever a method is named (the command line, unit
JSON, stored records) as the method's name, which is also what ``twolip learn --proposer``
and ``twolip.learn(method=...)`` call it."""
KEY_SPELLING = {name: old for old, name in METHOD_ALIASES.items()}
"""How unit keys spell those methods: by their aliases, as the keys of the committed results
folders have it, so a results folder keeps its finished units."""


def canonical_method(name: str) -> str:
    """``name`` with an alias replaced by its method (``oracle-dsl:500`` is ``dsl:500``)."""
    base, colon, budget = name.partition(":")
    return METHOD_ALIASES.get(base, base) + colon + budget
