"""Tables and figures from sweep records: summary CSV, markdown table, the paper's plots."""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twolip import safe_io
from twolip.experiments.unit import RUN_OPTIONS

SUMMARY_FIELDS = (
    "task",
    "method",
    "num_demos",
    "seeds",
    "errors",
    "test_mean",
    "test_se",
    "train_mean",
    "train_se",
    "generated_mean",
    "generated_se",
    "features_mean",
    "learn_seconds_mean",
)


def _mean_se(values: Sequence[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    arr = np.asarray(values, dtype=np.float64)
    se = float(arr.std(ddof=1) / math.sqrt(len(arr))) if len(arr) > 1 else 0.0
    return float(arr.mean()), se


def summarize(
    records: Iterable[dict[str, Any]], method_key: str = "method"
) -> list[dict[str, Any]]:
    """Mean and standard error over seeds per (task, method, demonstrations)."""
    groups: dict[tuple[str, str, int], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        groups[(r["task"], method_label(r, method_key), r["num_demos"])].append(r)
    rows = []
    for (task, method, n), recs in sorted(groups.items()):
        ok = [r for r in recs if r.get("status") == "ok"]
        row: dict[str, Any] = {
            "task": task,
            "method": method,
            "num_demos": n,
            "seeds": len(ok),
            "errors": len(recs) - len(ok),
        }
        for split in ("test", "train", "generated"):
            vals = [r[f"{split}_rate"] for r in ok if f"{split}_rate" in r]
            row[f"{split}_mean"], row[f"{split}_se"] = _mean_se(vals)
        feats = [r["features"] for r in ok if r.get("features") is not None]
        row["features_mean"] = float(np.mean(feats)) if feats else math.nan
        secs = [r["learn_seconds"] for r in ok]
        row["learn_seconds_mean"] = float(np.mean(secs)) if secs else math.nan
        rows.append(row)
    return rows


LEARNED_LIBRARIES = ("guided", "llm", "transfer")
"""Methods whose features are a library twolip learned (points beside the oracle's budgets in
Figure 2)."""


def method_label(record: dict[str, Any], method_key: str = "method") -> str:
    """The method with its options, as in the tables: one label per unit key, so the options
    that only say how a unit runs (:data:`~twolip.experiments.unit.RUN_OPTIONS`, e.g. an LLM
    timeout given on resuming a sweep) do not split one method into several rows."""
    label = str(record[method_key])
    opts = {k: v for k, v in (record.get("options") or {}).items() if k not in RUN_OPTIONS}
    if opts:
        label += "[" + ",".join(f"{k}={v}" for k, v in sorted(opts.items())) + "]"
    return label


CSV_DIGITS = 3
"""Decimal places of every number in a written table (success rates, errors, seconds)."""


def csv_value(value: Any) -> Any:
    """``value`` as a table cell: floats rounded to :data:`CSV_DIGITS` places (NaN kept)."""
    if isinstance(value, float | np.floating) and math.isfinite(value):
        return round(float(value), CSV_DIGITS)
    return value


def write_summary_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    with safe_io.writing(path, "summary table"), path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=SUMMARY_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: csv_value(row.get(k)) for k in SUMMARY_FIELDS})


def markdown_table(rows: Sequence[dict[str, Any]], split: str = "test") -> str:
    """Task x method rows, one column per demonstration count: 'mean ± se' success."""
    demos = sorted({r["num_demos"] for r in rows})
    by_key = {(r["task"], r["method"], r["num_demos"]): r for r in rows}
    pairs = sorted({(r["task"], r["method"]) for r in rows})
    head = ["task", "method", *(f"{n} demo{'s' if n > 1 else ''}" for n in demos), "features"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for task, method in pairs:
        cells = []
        feats = []
        for n in demos:
            r = by_key.get((task, method, n))
            if r is None or r["seeds"] == 0:
                cells.append("–")
                continue
            mean = r[f"{split}_mean"]
            if math.isnan(mean):  # finished, but nothing on this split (--generated 0)
                cells.append("–")
            else:
                cells.append(f"{mean:.2f} ± {r[f'{split}_se']:.2f}")
            if not math.isnan(r["features_mean"]):
                feats.append(r["features_mean"])
        feat = f"{np.mean(feats):.0f}" if feats else "–"
        lines.append("| " + " | ".join([task, method, *cells, feat]) + " |")
    return "\n".join(lines)


def _figure(size: tuple[float, float], nrows: int = 1, ncols: int = 1) -> tuple[Any, Any]:
    """A figure and its axes grid, drawn by Agg without pyplot: the caller's matplotlib backend
    is left as it was."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _legend(ax: Any, **kwargs: Any) -> None:
    """A legend on ``ax`` when something labelled is drawn there (matplotlib would warn, past
    ``--quiet``, of an empty one: a sweep whose units all failed has nothing to plot)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, **kwargs)


def _save(fig: Any, path: Path) -> Any:
    """Lay ``fig`` out, write it to ``path`` and return it (the plot functions all do)."""
    fig.tight_layout()
    with safe_io.writing(path, "figure"):
        fig.savefig(path, dpi=110)
    return fig


def plot_curves(
    rows: Sequence[dict[str, Any]], path: Path, split: str = "test", title: str = ""
) -> Any:
    """Figure 3 (held-out) / Figure A.2 (train): success vs demonstrations, SE bands."""
    tasks = sorted({r["task"] for r in rows})
    methods = sorted({r["method"] for r in rows})
    fig, axes = _figure((3.2 * len(tasks), 3.0), 1, len(tasks))
    for ax, task in zip(axes[0], tasks, strict=True):
        for method in methods:
            pts = sorted(
                (r["num_demos"], r[f"{split}_mean"], r[f"{split}_se"])
                for r in rows
                if r["task"] == task and r["method"] == method and r["seeds"]
            )
            if not pts:
                continue
            x, m, se = (np.array(v, dtype=float) for v in zip(*pts, strict=True))
            ax.plot(x, m, marker="o", label=method)
            ax.fill_between(x, m - se, m + se, alpha=0.2)
        demos = sorted({r["num_demos"] for r in rows if r["task"] == task})
        ax.set_xticks(demos)  # demonstrations are whole numbers: a tick at each count run
        ax.set_title(task, fontsize=10)
        ax.set_xlabel("demonstrations")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel(f"{split} success")
    _legend(axes[0][-1], loc="lower right")
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def plot_features(rows: Sequence[dict[str, Any]], path: Path, split: str = "test") -> Any:
    """Figure 2: success vs number of features (guided/LLM libraries vs oracle budgets)."""
    from matplotlib.ticker import NullFormatter

    tasks = sorted({r["task"] for r in rows})
    fig, axes = _figure((3.2 * len(tasks), 3.0), 1, len(tasks))
    for ax, task in zip(axes[0], tasks, strict=True):
        oracle = sorted(
            (r["features_mean"], r[f"{split}_mean"])
            for r in rows
            if r["task"] == task
            and r["method"].partition(":")[0].partition("[")[0] == "dsl"
            and r["seeds"]
            and not math.isnan(r["features_mean"])
        )
        if oracle:
            ax.plot(*zip(*oracle, strict=True), marker="s", label="oracle DSL (kept programs)")
        learned = {r["method"] for r in rows if r["method"].partition("[")[0] in LEARNED_LIBRARIES}
        for method in sorted(learned):
            pts = [
                (r["features_mean"], r[f"{split}_mean"])
                for r in rows
                if r["task"] == task and r["method"] == method and r["seeds"]
            ]
            if pts:
                ax.scatter(*zip(*pts, strict=True), label=method, zorder=3)
        ax.set_xscale("log")
        ax.set_xlim(5, 5000)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(task, fontsize=10)
        ax.set_xlabel("features (log scale)")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel(f"{split} success")
    _legend(axes[0][-1], loc="lower right")
    return _save(fig, path)


def plot_bars(
    groups: dict[str, dict[str, tuple[float, float]]], path: Path, ylabel: str, title: str
) -> Any:
    """Grouped bars with SE whiskers (Figure 4a's transfer comparison)."""
    names = list(groups)
    series = sorted({s for g in groups.values() for s in g})
    fig, axes = _figure((1.6 + 1.4 * len(names), 3.0))
    ax = axes[0][0]
    width = 0.8 / max(len(series), 1)
    for k, s in enumerate(series):
        xs = np.arange(len(names)) + k * width
        vals = [groups[n].get(s, (math.nan, 0.0)) for n in names]
        ax.bar(xs, [v[0] for v in vals], width, yerr=[v[1] for v in vals], label=s, capsize=3)
    ax.set_xticks(np.arange(len(names)) + width * (len(series) - 1) / 2, names)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    _legend(ax)
    return _save(fig, path)


def plot_rounds(records: Sequence[dict[str, Any]], path: Path) -> Any:
    """Figure A.3: accuracy and collision metrics vs the repair-round budget."""
    by_r: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        if r.get("status") == "ok":
            by_r[int((r.get("options") or {}).get("rounds", 0))].append(r)
    xs = sorted(by_r)
    fig, axes = _figure((8, 3), 1, 2)
    a, b = axes[0]
    for split in ("train", "test", "generated"):
        if not all(f"{split}_rate" in r for x in xs for r in by_r[x]):
            continue  # e.g. no generated instances (--generated 0)
        m = [np.mean([r[f"{split}_rate"] for r in by_r[x]]) for x in xs]
        a.plot(xs, m, marker="o", label=split)
    a.set_xticks(xs)
    a.set_xlabel("repair rounds (budget)")
    a.set_ylabel("success")
    a.set_ylim(-0.05, 1.05)
    _legend(a)
    for key in ("mixed_buckets", "collision_pairs"):
        b.plot(xs, [np.mean([r[key] for r in by_r[x]]) for x in xs], marker="o", label=key)
    b.set_xticks(xs)
    b.set_xlabel("repair rounds (budget)")
    b.set_yscale("symlog")
    _legend(b)
    return _save(fig, path)
