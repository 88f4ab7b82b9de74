"""Run stored sweep units again and compare their records with the stored ones, field by field.

A change meant to be output-neutral must give every rerun unit the record it stored (timings,
versions, worker ids and LLM usage aside). Picks the stored units of the given tasks and
methods (about ``--limit`` of them, spread evenly over each task and method), runs each with ``run_unit`` and prints
one line per unit, then the number that differ; exits 1 when any does.
Run: python scripts/recheck_records.py results/offline/results.sqlite --methods guided
     dsl lpp --demos 1 2 3 --seeds 0 --limit 30
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from twolip.experiments.method_names import canonical_method
from twolip.experiments.methods import run_unit
from twolip.experiments.store import ResultStore
from twolip.experiments.unit import Unit

IGNORED = {"learn_seconds", "eval_seconds", "settings_version", "llm_usage", "seconds", "pid"}
"""Fields that say how long or with which build a unit ran, not what it computed."""


def _comparable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _comparable(v) for k, v in value.items() if k not in IGNORED}
    if isinstance(value, list):
        return [_comparable(v) for v in value]
    return value


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store", type=Path, help="a results.sqlite")
    ap.add_argument("--tasks", nargs="+")
    ap.add_argument("--methods", nargs="+")
    ap.add_argument("--demos", nargs="+", type=int)
    ap.add_argument("--seeds", nargs="+", type=int)
    ap.add_argument("--limit", type=int, default=20)
    args = ap.parse_args()
    if args.methods:  # an alias reads as its method
        args.methods = [canonical_method(m) for m in args.methods]
    chosen = []
    for _, record in sorted(ResultStore(args.store).keyed_records(), key=lambda kr: kr[0]):
        if record.get("status") != "ok":
            continue
        if args.tasks and record["task"] not in args.tasks:
            continue
        if args.methods and record["method"] not in args.methods:
            continue
        if args.demos and record["num_demos"] not in args.demos:
            continue
        if args.seeds and record["seed"] not in args.seeds:
            continue
        chosen.append(record)
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for record in chosen:
        groups.setdefault((record["task"], record["method"]), []).append(record)
    per_group = max(1, args.limit // max(1, len(groups)))
    chosen = [
        group[round(i * (len(group) - 1) / max(1, per_group - 1))]
        for group in groups.values()
        for i in range(min(per_group, len(group)))
    ]
    differ = 0
    for stored in chosen:
        unit = Unit.of_record(stored)
        fresh = run_unit(unit)
        same = _comparable(fresh) == _comparable(stored)
        differ += not same
        fields = sorted(
            k
            for k in set(stored) | set(fresh)
            if k not in IGNORED and stored.get(k) != fresh.get(k)
        )
        print(
            f"{'same' if same else 'DIFFERS'}  {unit.task} {unit.method} n={unit.num_demos} "
            f"seed={unit.seed}" + ("" if same else f"  ({', '.join(fields)})"),
            flush=True,
        )
    print(f"{len(chosen) - differ} of {len(chosen)} reruns give the stored record")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
