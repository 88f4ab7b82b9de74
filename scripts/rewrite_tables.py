"""Rewrite each results folder's tables and figures from the records stored in its
results.sqlite, with the current writers (numbers rounded to 3 places, methods by their names),
without running any unit: what the sweep that made the folder writes when it finishes.

    .venv/bin/python scripts/rewrite_tables.py results/offline results/generated100 \\
        results/features results/ablation results/transfer

A folder holding ``ablation.md`` is rewritten as ``twolip ablate`` writes it, one holding
``transfer.md`` as ``twolip transfer`` does (with its records' number of demonstrations), any
other as ``twolip curves`` does.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twolip.experiments import definitions
from twolip.experiments.sweep import ResultStore


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="results folders (results.sqlite inside)")
    args = ap.parse_args()
    for folder in args.folders:
        records = ResultStore(folder / "results.sqlite").records()
        if (folder / "ablation.md").exists():
            definitions.write_ablation(records, folder)
        elif (folder / "transfer.md").exists():
            demos = sorted({int(r["num_demos"]) for r in records})
            if len(demos) != 1:
                raise SystemExit(f"{folder}: expected one number of demonstrations, got {demos}")
            definitions.write_transfer(records, folder, demos[0])
        else:
            definitions.write_curves(records, folder)
        print(f"rewrote {folder} ({len(records)} records)")


if __name__ == "__main__":
    main()
