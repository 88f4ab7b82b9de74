"""Reading the JSON of an LLM reply: the object, then its schema (paper Appendix E).

A reply must hold a JSON object ``{"features": [{"id", "name", "source", "description"?}]}``,
bare, inside a ```json fence or with prose around it. Whatever is wrong with it becomes one
:class:`ReplyError` whose message is sent back to the LLM as the re-prompt. Sources are not
looked at here beyond their placeholders (:mod:`twolip.induction.templates`).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from twolip.errors import TwolipError
from twolip.features.source_check import MAX_SOURCE_CHARS
from twolip.induction.templates import PLACEHOLDERS, unknown_placeholders

MAX_LISTED_PROBLEMS = 12
MAX_NAME_CHARS = 200
MAX_DESCRIPTION_CHARS = 1000
"""Names and descriptions from a reply are cut to these lengths: they are echoed into every
later prompt, the transcript and the model."""
MAX_PROBLEM_CHARS = 500
"""Each problem a re-prompt lists is cut to this length: the re-prompt echoes the reply's own
text (ids, keys, placeholder names), and uncut it would grow with every attempt."""


class ReplyError(TwolipError, ValueError):
    """A reply that cannot be used; the message says what is wrong (it is the re-prompt)."""


@dataclass(frozen=True)
class FeatureSpec:
    """One entry of a reply, as the LLM wrote it (``source`` may be a template)."""

    id: str
    name: str
    source: str
    description: str = ""


# Possessive quantifiers (*+): the blanks around the language tag never trade characters,
# so a fence line of many blanks costs linear time, not quadratic (a 1 MB reply would hang).
_FENCE = re.compile(r"```[ \t]*+([A-Za-z0-9_-]*+)[ \t]*+\r?\n(.*?)```", re.DOTALL)
_DECODER = json.JSONDecoder(strict=False)  # tolerate raw newlines/tabs inside strings
_MAX_SCAN_STARTS = 50


def extract_json(text: str) -> Any:
    """The JSON object in a reply: the whole text, a fenced block, or the first object in prose.

    An object with a ``features`` key wins over other objects found on the way.
    """
    if not isinstance(text, str) or not text.strip():
        raise ReplyError('the reply is empty; expected a JSON object {"features": [...]}')
    found: list[Any] = []
    first_error: str | None = None

    def attempt(candidate: str) -> bool:
        nonlocal first_error
        try:
            value = _DECODER.decode(candidate.strip())
        except json.JSONDecodeError as exc:
            if first_error is None:
                first_error = f"line {exc.lineno}, column {exc.colno}: {exc.msg}"
            return False
        except RecursionError:  # JSON nested thousands deep: refused like any bad JSON
            first_error = first_error or "JSON nested too deeply"
            return False
        found.append(value)
        return isinstance(value, dict) and "features" in value

    if attempt(text):
        return found[-1]
    for match in _FENCE.finditer(text):
        if attempt(match.group(2)):
            return found[-1]
    starts = [m.start() for m in re.finditer(r"\{", text)][:_MAX_SCAN_STARTS]
    for i in starts:
        try:
            value, _ = _DECODER.raw_decode(text, i)
        except json.JSONDecodeError as exc:
            if first_error is None:
                first_error = f"line {exc.lineno}, column {exc.colno}: {exc.msg}"
            continue
        except RecursionError:
            first_error = first_error or "JSON nested too deeply"
            continue
        found.append(value)
        if isinstance(value, dict) and "features" in value:
            return value
    dicts = [v for v in found if isinstance(v, dict)]
    if dicts:
        return dicts[0]
    if found:
        return found[0]
    raise ReplyError(
        "the reply holds no valid JSON object"
        + (f" (JSON error at {first_error})" if first_error else "")
        + '; expected a JSON object {"features": [...]}, with strings escaped as JSON requires '
        '(newlines in a source as \\n, quotes as \\")'
    )


def parse_reply(text: str) -> list[FeatureSpec]:
    """The feature entries of a reply, or a ReplyError listing every schema problem."""
    data = extract_json(text)
    expected = (
        'expected a JSON object {"features": [{"id": "...", "name": "...", "source": "def '
        'f(s, a): ...", "description": "..."}]}'
    )
    if not isinstance(data, dict):
        raise ReplyError(f"the JSON is a {type(data).__name__}, not an object; {expected}")
    items = data.get("features")
    if items is None:
        keys = ", ".join(_cut(repr(k), 60) for k in list(data)[:5]) or "none"
        raise ReplyError(f"the JSON object has no 'features' key (keys: {keys}); {expected}")
    if not isinstance(items, list):
        raise ReplyError(f"'features' is a {type(items).__name__}, not a list; {expected}")
    if not items:
        raise ReplyError(f"'features' is an empty list; propose at least one feature; {expected}")
    problems: list[str] = []
    specs: list[FeatureSpec] = []
    for pos, item in enumerate(items):
        where = f"features[{pos}]"
        if not isinstance(item, dict):
            problems.append(f"{where} is a {type(item).__name__}, not an object")
            continue
        bad = False
        for key in ("id", "name", "source"):
            value = item.get(key)
            if not isinstance(value, str) or not value.strip():
                got = "missing" if key not in item else f"a {type(value).__name__} {value!r:.40}"
                problems.append(f"{where}.{key} must be a non-empty string, got {got}")
                bad = True
        description = item.get("description", "")
        if description is None:
            description = ""
        if not isinstance(description, str):
            problems.append(f"{where}.description must be a string if given")
            bad = True
        if bad:
            continue
        source = item["source"]
        if len(source) > MAX_SOURCE_CHARS:
            problems.append(
                f"{where}.source is {len(source)} characters; the limit is {MAX_SOURCE_CHARS}"
            )
            continue
        unknown = unknown_placeholders(source)
        if unknown:
            names = _cut(", ".join("${" + u + "}" for u in unknown), MAX_NAME_CHARS)
            problems.append(
                f"{where} ({_cut(item['id'], 60)}) uses unknown placeholder(s) {names}; allowed: "
                + ", ".join("${" + p + "}" for p in PLACEHOLDERS)
            )
            continue
        specs.append(
            FeatureSpec(
                _cut(item["id"].strip(), MAX_NAME_CHARS),
                _cut(item["name"].strip(), MAX_NAME_CHARS),
                source,
                _cut(description, MAX_DESCRIPTION_CHARS),
            )
        )
    if problems:
        shown = [_cut(p, MAX_PROBLEM_CHARS) for p in problems[:MAX_LISTED_PROBLEMS]]
        more = len(problems) - len(shown)
        raise ReplyError(
            f"{len(problems)} problem(s) in the reply: "
            + "; ".join(shown)
            + (f"; and {more} more" if more > 0 else "")
        )
    return specs


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
