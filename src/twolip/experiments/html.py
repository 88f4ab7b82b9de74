"""The run report's HTML machinery: a Jinja2 environment with autoescaping (every value from a
run is escaped; only the report's own style and script go in as they are), the filters that
turn values into text, and the Content-Security-Policy that lets only that style and script run
(by hash) and blocks the network. The page itself is ``templates/report.html.j2``."""

from __future__ import annotations

import base64
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from functools import cache
from importlib.resources import files
from typing import Any

import jinja2
import numpy as np
from markupsafe import Markup

from twolip.safe_io import terminal_safe


def format_value(value: object) -> str:
    """A value as report text: numbers rounded (4 significant digits), lists comma-joined."""
    if isinstance(value, bool) or value is None:
        return "–" if value is None else str(value).lower()
    if isinstance(value, float | np.floating):
        f = float(value)
        return f"{f:.4g}" if math.isfinite(f) else str(f)
    if isinstance(value, str | int | np.integer):
        return str(value)
    if isinstance(value, list | tuple) and all(
        isinstance(v, str | int | float | bool) or v is None for v in value
    ):
        return ", ".join(format_value(v) for v in value) if value else "none"
    return json.dumps(value, default=str, ensure_ascii=False)


def is_rows(value: object) -> bool:
    """A non-empty list of mappings: shown as a table of its own."""
    return (
        isinstance(value, list | tuple)
        and bool(value)
        and all(isinstance(v, Mapping) for v in value)
    )


def columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    out: list[str] = []
    for row in rows:
        out.extend(k for k in row if k not in out)
    return out


def cells(rows: Sequence[Mapping[str, Any]]) -> list[list[Any]]:
    cols = columns(rows)
    return [[row.get(c, "") for c in cols] for row in rows]


def visible(value: Any) -> Any:
    """Every text the page shows with control characters and bidirectional overrides written
    as escapes, as on the terminal: a feature name holding U+202E could otherwise reorder what
    the report shows of its source. The report's own markup (:class:`Markup`) passes as is."""
    if isinstance(value, str) and not isinstance(value, Markup):
        return terminal_safe(value)
    return value


@cache
def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("twolip.experiments", "templates"),
        autoescape=True,
        finalize=visible,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    env.filters.update(fmt=format_value, columns=columns, cells=cells)
    env.tests["rows"] = is_rows
    return env


def asset(name: str) -> str:
    return files("twolip.experiments").joinpath("templates", name).read_text(encoding="utf-8")


def sha256_source(text: str) -> str:
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return "'sha256-" + base64.b64encode(digest).decode("ascii") + "'"


def render_page(template: str, **context: Any) -> str:
    """``template`` rendered with the report's style and script inline and the CSP that admits
    exactly them (``css``, ``script`` and ``csp`` are added to ``context``)."""
    css, script = asset("report.css"), asset("report.js")
    csp = (
        "default-src 'none'; img-src data:; "
        f"style-src {sha256_source(css)}; script-src {sha256_source(script)}; "
        "base-uri 'none'; form-action 'none'"
    )
    return (
        environment()
        .get_template(template)
        .render(
            css=Markup(css),  # the report's own files, hashed into the CSP
            script=Markup(script),
            csp=csp,
            **context,
        )
    )
