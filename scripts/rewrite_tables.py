"""Rewrite each results folder's summary.csv from the records stored in its results.sqlite,
with the current table writer (numbers rounded to 3 places), without running any unit.

    .venv/bin/python scripts/rewrite_tables.py results/offline results/generated100 results/features
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twolip.experiments import outputs
from twolip.experiments.sweep import ResultStore


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="results folders (results.sqlite inside)")
    args = ap.parse_args()
    for folder in args.folders:
        records = ResultStore(folder / "results.sqlite").records()
        outputs.write_summary_csv(outputs.summarize(records), folder / "summary.csv")
        print(f"wrote {folder / 'summary.csv'} ({len(records)} records)")


if __name__ == "__main__":
    main()
