"""The LLM proposer's prompts (paper Appendix E): the shipped templates filled with the
environment, the feature interface, the placeholders, the encoded demonstrations and the
current library, each within a character budget."""

from __future__ import annotations

import ast
import re
import string
from collections.abc import Sequence
from importlib import resources
from typing import Any

from twolip.data import Demonstration
from twolip.errors import SourceParseError
from twolip.features.library import Feature
from twolip.features.source_parse import parse_source
from twolip.games import Game
from twolip.induction.replies import (
    K_VALUES,
    MAX_EXPANSIONS_PER_TEMPLATE,
    MAX_FEATURES_PER_REPLY,
    shortcut_rules_text,
)
from twolip.llm.encoding import encode_demonstrations, environment_description, feature_interface
from twolip.llm.messages import MAX_REPROMPT_ERROR_CHARS, clip
from twolip.llm.views import DIRECTIONS

Messages = list[dict[str, Any]]


def load_prompt(name: str) -> tuple[string.Template, string.Template]:
    """The (system, user) templates of a prompt file shipped in ``induction/prompts``."""
    text = resources.files("twolip.induction").joinpath("prompts", name).read_text("utf-8")
    parts = re.split(r"^\[(system|user)\][ \t]*\n", text, flags=re.MULTILINE)
    sections = dict(zip(parts[1::2], parts[2::2], strict=True))
    if set(sections) != {"system", "user"}:
        raise ValueError(f"prompt {name}: expected a [system] and a [user] section")
    return string.Template(sections["system"].strip()), string.Template(sections["user"].strip())


def placeholders_text(game: Game) -> str:
    """What each template placeholder ranges over in this game."""
    tokens = ", ".join(repr(t) for t in game.tokens)
    dirs = ", ".join(f"({dr}, {dc}) {name}" for name, dr, dc in DIRECTIONS)
    ks = ", ".join(str(k) for k in K_VALUES)
    return "\n".join(
        [
            f"- ${{TOKEN}}, ${{TOKEN_A}}, ${{TOKEN_B}}: a token as a quoted string literal, one of "
            f"{tokens}; e.g. s[r][c] == ${{TOKEN}}. TOKEN_A and TOKEN_B never take the same token.",
            f"- ${{DIR}}: a direction as a tuple literal (dr, dc), one of {dirs}; e.g. "
            "dr, dc = ${DIR}.",
            f"- ${{K}}: a small integer, one of {ks}; e.g. for k in range(1, ${{K}} + 1).",
        ]
    )


def common_values(game: Game, demos: Sequence[Demonstration]) -> dict[str, str]:
    return {
        "environment": environment_description(game, demos),
        "interface": feature_interface(),
        "placeholders": placeholders_text(game),
        "shortcut_rules": shortcut_rules_text("  - "),
        "max_per_template": str(MAX_EXPANSIONS_PER_TEMPLATE),
        "max_total": str(MAX_FEATURES_PER_REPLY),
    }


def chat(system: str, user: str) -> Messages:
    return [{"role": "system", "content": system}, {"role": "user", "content": user}]


def initial_messages(
    game: Game, demos: Sequence[Demonstration], prompt_chars: int
) -> tuple[Messages, list[str]]:
    system_t, user_t = load_prompt("feature_generation.txt")
    values = common_values(game, demos)
    system = system_t.substitute(values)
    fixed = len(system) + len(user_t.substitute(values, demonstrations=""))
    encoded = encode_demonstrations(game, demos, max(0, prompt_chars - fixed))
    user = user_t.substitute(values, demonstrations=encoded.text)
    return chat(system, user), encoded.omitted


def initial_prompt(
    game: Game, demos: Sequence[Demonstration], prompt_chars: int = 24_000
) -> Messages:
    """The initial feature-generation prompt (E.1) as chat messages.

    The demonstrations get what ``prompt_chars`` leaves after the fixed text, so the messages
    stay within ``prompt_chars`` characters unless the fixed text alone is longer.
    """
    return initial_messages(game, demos, prompt_chars)[0]


# ------------------------------------------------------------------------------ library text
def _family(name: str) -> tuple[str, str]:
    """``name[token=empty]`` -> (``name``, ``token=empty``)."""
    if name.endswith("]") and "[" in name:
        base, _, rest = name.partition("[")
        return base, rest[:-1]
    return name, ""


def source_excerpt(source: str, limit: int = 160) -> str:
    """The body of a feature on one line (def line and docstring left out)."""
    lines = source.strip().splitlines()
    start = 1 if lines and lines[0].lstrip().startswith("def ") else 0
    try:
        fn = next(n for n in parse_source(source).body if isinstance(n, ast.FunctionDef))
    except (SourceParseError, StopIteration):
        fn = None
    if fn is not None and fn.body:
        body = fn.body
        if (
            len(body) > 1
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            body = body[1:]
        lines = source.splitlines()
        start = body[0].lineno - 1
    text = "; ".join(ln.strip() for ln in lines[start:] if ln.strip())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _families(n: int) -> str:
    return "family" if n == 1 else "families"


def library_text(library: Sequence[Feature], budget: int) -> str:
    """The current library by family: name, variants, description and a code excerpt."""
    if not library:
        return "The library is empty."
    families: dict[str, list[Feature]] = {}
    for f in library:
        families.setdefault(_family(f.name)[0], []).append(f)
    head = (
        f"{len(library)} feature(s) in {len(families)} {_families(len(families))}; "
        "name[variants]: description."
    )
    lines = [head]
    used = len(head)
    for shown, (base, members) in enumerate(families.items()):
        variants = "|".join(v for v in (_family(f.name)[1] for f in members) if v)
        if len(variants) > 120:
            variants = variants[:117] + "..."
        first = members[0]
        label = f"{base}[{variants}]" if variants else base
        count = f" ({len(members)} variants)" if len(members) > 1 else ""
        desc = (first.description or "(no description)").strip()
        desc = desc if len(desc) <= 200 else desc[:197] + "..."
        code = source_excerpt(first.source) if first.kind == "source" else first.source[:160]
        line = f"- {label}{count}: {desc} Code: `{code}`"
        left = len(families) - shown
        tail = f"(and {left} more {_families(left)} not shown)"
        if used + len(line) + 1 + len(tail) + 1 > budget and shown:
            lines.append(tail)
            break
        lines.append(line)
        used += len(line) + 1
    return "\n".join(lines)


def names_text(names: Sequence[str], budget: int) -> str:
    out: list[str] = []
    used = 0
    for i, name in enumerate(names):
        if used + len(name) + 2 > budget:
            out.append(f"and {len(names) - i} more")
            break
        out.append(name)
        used += len(name) + 2
    return ", ".join(out) if out else "none"


def reprompt(error: str) -> str:
    return (
        f"Your reply could not be used: {clip(error, MAX_REPROMPT_ERROR_CHARS)}\n"
        'Reply again with only one JSON object {"features": [{"id": "...", "name": "...", '
        '"description": "...", "source": "def f(s, a):\\n    ..."}]} and no other text.'
    )
