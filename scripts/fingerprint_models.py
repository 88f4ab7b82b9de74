"""Hash the models the default guided learner produces, to check that a change is output-neutral.

Learns every paper task from 4 demonstration draws (3 demos seed 0, 10 seed 0, 2 seed 1, 5 seed
2) and writes one SHA-256 prefix per model (its JSON without timings, versions and the learning
settings block) to OUT. Run it on two commits and diff the files: identical hashes mean the
same features, rules, weights, rounds and strategy scores.
With ``--ignore-ids`` the feature ids are left out (the features' programs, the rules, weights
and refusals are kept; a round's ids become counts), for a change that only renumbers features.
Run: python scripts/fingerprint_models.py OUT.json [--proposer dsl] [--ignore-ids]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
from typing import Any

from twolip.data import choose_demonstrations
from twolip.games import PAPER_TASKS
from twolip.pipeline import LearnSettings, learn_policy

DRAWS = ((3, 0), (10, 0), (2, 1), (5, 2))


def _without_timings(model: dict[str, Any]) -> dict[str, Any]:
    model.pop("versions", None)
    model["settings"].pop("learning", None)
    stats = model["stats"]
    stats.pop("learn_seconds", None)
    for record in [*stats.get("strategies", []), *stats.get("rounds", [])]:
        record.pop("seconds", None)
    return model


def _without_ids(model: dict[str, Any]) -> dict[str, Any]:
    for feature in model["features"]:
        feature.pop("id", None)
    stats = model["stats"]
    for refusal in stats.get("refused", []):
        refusal.pop("feature_id", None)
        refusal["reason"] = _TWIN.sub("duplicates a feature", str(refusal.get("reason")))
    for record in stats.get("rounds", []):
        for key in ("proposed", "accepted"):
            if isinstance(record.get(key), list):
                record[key] = len(record[key])
        if isinstance(record.get("rejected"), dict):
            record["rejected"] = sorted(
                _TWIN.sub("duplicates a feature", str(r)) for r in record["rejected"].values()
            )
    return model


_TWIN = re.compile(r"duplicates \S+")
"""A duplicate's reason names its twin by id."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="where the hashes are written (JSON)")
    ap.add_argument("--proposer", choices=["guided", "dsl"], default="guided")
    ap.add_argument("--ignore-ids", action="store_true", help="leave the feature ids out")
    args = ap.parse_args()
    out: dict[str, str] = {}
    for task in PAPER_TASKS:
        for n, seed in DRAWS:
            settings = LearnSettings(proposer=args.proposer)
            settings.learner.seed = seed
            result = learn_policy(task, choose_demonstrations(n, seed), settings)
            model = _without_timings(result.policy.to_json())
            if args.ignore_ids:
                model = _without_ids(model)
            digest = hashlib.sha256(json.dumps(model, sort_keys=True, default=str).encode())
            out[f"{task}/{n}/{seed}"] = digest.hexdigest()[:16]
            print(task, n, seed, out[f"{task}/{n}/{seed}"], flush=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
