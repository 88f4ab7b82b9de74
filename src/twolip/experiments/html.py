"""Escaped HTML for the run report: every string from a run goes through :func:`escape`; a
:class:`Markup` is text already built from escaped parts. The page's fixed style and script,
and the Content-Security-Policy that lets only them run (by hash) and blocks the network."""

from __future__ import annotations

import base64
import hashlib
import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np


class Markup(str):
    """Text that is already safe HTML (built here from escaped parts); never wrap run data."""


def escape(value: object) -> str:
    return html.escape(str(value), quote=True)


def cell_html(value: object) -> str:
    return value if isinstance(value, Markup) else escape(format_value(value))


def format_value(value: object) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f"{f:.4g}" if math.isfinite(f) else str(f)
    if isinstance(value, str | int | np.integer):
        return str(value)
    return json.dumps(value, default=str, ensure_ascii=False)


def table(headers: Sequence[str], rows: Iterable[Sequence[object]], cls: str = "") -> Markup:
    attr = f' class="{escape(cls)}"' if cls else ""
    head = "".join(f"<th>{escape(h)}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{cell_html(v)}</td>" for v in row) + "</tr>" for row in rows
    )
    return Markup(f"<table{attr}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")


def kv_table(data: Mapping[str, Any], key: str = "setting") -> Markup:
    return table([key, "value"], ((str(k), v) for k, v in data.items()), "kv")


def pre(text: str, cls: str = "") -> Markup:
    attr = f' class="{escape(cls)}"' if cls else ""
    return Markup(f"<pre{attr}>{escape(text)}</pre>")


CSS = """
body{font:14px/1.45 system-ui,sans-serif;margin:0 auto;max-width:1200px;padding:0 16px 40px;
color:#1d1d1d}
h1{margin:18px 0 4px}h2{border-bottom:2px solid #ddd;padding-bottom:3px;margin-top:30px}
nav a{margin-right:12px}
table{border-collapse:collapse;margin:8px 0}
th,td{border:1px solid #d4d4d4;padding:3px 7px;vertical-align:top;text-align:left}
th{background:#f1f1f1}
pre{background:#f7f7f7;border:1px solid #e2e2e2;padding:6px 8px;overflow-x:auto;
white-space:pre-wrap;margin:4px 0}
pre.rule{font-size:15px;background:#eef5ff;border-color:#b9d2f5}
code{font-size:12.5px}
.muted{color:#666}
.gallery{display:flex;flex-wrap:wrap;gap:12px}
.clip{margin:0;padding:6px;border:2px solid #ccc;border-radius:4px;max-width:340px}
.clip.success{border-color:#43a047}.clip.failure{border-color:#e53935}
.clip.demo{border-color:#1e88e5}
.clip img{display:block;image-rendering:pixelated}
figcaption{font-size:12px;margin-top:4px;overflow-wrap:anywhere}
.feature{border-left:3px solid #b9d2f5;padding-left:8px;margin:10px 0}
.feature h4{margin:0}
.charts{display:flex;flex-wrap:wrap;gap:10px}
table.library td{max-width:420px;overflow-wrap:anywhere}
table.library td:first-child{white-space:nowrap}
#js-errors{color:#b00020;background:#fff0f0;border-color:#f3b3b3}
"""

SCRIPT = """
(function () {
  "use strict";
  var errors = [];
  function showErrors() {
    var box = document.getElementById("js-errors");
    if (box) { box.textContent = errors.join("\\n"); box.hidden = errors.length === 0; }
  }
  window.onerror = function (message, source, line, column) {
    errors.push(String(message) + " at " + String(source) + ":" + line + ":" + column);
    showErrors();
    return false;
  };
  window.addEventListener("unhandledrejection", function (event) {
    errors.push("unhandled rejection: " + String(event.reason));
    showErrors();
  });
  document.addEventListener("DOMContentLoaded", function () {
    var toggle = document.getElementById("toggle-sources");
    if (toggle) {
      toggle.addEventListener("click", function () {
        var open = toggle.textContent.indexOf("show") === 0;
        document.querySelectorAll("details.src").forEach(function (d) { d.open = open; });
        toggle.textContent = open ? "hide all sources" : "show all sources";
      });
    }
    var filter = document.getElementById("feature-filter");
    if (filter) {
      filter.addEventListener("input", function () {
        var needle = filter.value.toLowerCase();
        document.querySelectorAll("table.library tbody tr").forEach(function (row) {
          row.hidden = needle !== "" && row.textContent.toLowerCase().indexOf(needle) < 0;
        });
      });
    }
    showErrors();
    document.body.dataset.loaded = "yes";
  });
})();
"""


def sha256_source(text: str) -> str:
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return "'sha256-" + base64.b64encode(digest).decode("ascii") + "'"


CSP = (
    "default-src 'none'; img-src data:; "
    f"style-src {sha256_source(CSS)}; script-src {sha256_source(SCRIPT)}; "
    "base-uri 'none'; form-action 'none'"
)


def section(anchor: str, heading: str, body: str) -> str:
    return f'<section id="{anchor}"><h2>{escape(heading)}</h2>{body}</section>'
