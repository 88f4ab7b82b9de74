"""The same algorithm, timed: the LPP baseline against the original LPP code's learning times.

The LPP anchor (``../shared/anchors/lpp_fewshot.md``) reports how long the original LPP code
took to learn each of its 60 demonstration draws (programs, featurizing and the posterior; on a
2-core machine with other work alongside, so its times are noisy). The LPP baseline
(:mod:`twolip.baselines.lpp`) runs LPP's own learning choices on the same programs and the same
demonstrations, so the ratio of the two is the speed of this implementation, not of a
different learner. Each draw is learned once here, one process, one sandbox worker, and the
medians over the 5 seeds of each (task, demonstrations) are printed with LPP's, then the total
(``-`` where LPP reports 0 s: its table rounds to whole seconds).

Run: python benchmarks/bench_lpp.py [--tasks Chase ...] [--anchor PATH]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict
from pathlib import Path

from twolip.baselines.lpp import lpp_settings, read_anchor
from twolip.pipeline import learn_policy

ANCHOR = Path(__file__).resolve().parents[2] / "shared" / "anchors" / "lpp_fewshot.md"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--anchor", type=Path, default=ANCHOR)
    ap.add_argument("--tasks", nargs="+", help="only these tasks (default: every anchor task)")
    args = ap.parse_args()
    draws = [d for d in read_anchor(args.anchor) if not args.tasks or d.task in args.tasks]
    ours: dict[tuple[str, int], list[float]] = defaultdict(list)
    theirs: dict[tuple[str, int], list[float]] = defaultdict(list)
    for d in draws:
        settings = lpp_settings(d.seed, d.programs, workers=1)
        t0 = time.perf_counter()
        learn_policy(d.task, list(d.demonstrations), settings).policy.close()
        ours[(d.task, d.num_demos)].append(time.perf_counter() - t0)
        theirs[(d.task, d.num_demos)].append(d.learn_seconds)
    print(
        f"{'task':<16} {'demos':>5} {'programs':>8} {'LPP code s':>10} {'lpp here s':>10} {'x':>7}"
    )
    programs = {(d.task, d.num_demos): d.programs for d in draws}
    for key in sorted(ours):
        a, b = statistics.median(theirs[key]), statistics.median(ours[key])
        print(
            f"{key[0]:<16} {key[1]:>5} {programs[key]:>8} {a:>10.1f} {b:>10.2f} {f'{a / b:.0f}' if a > 0 else '-':>7}"
        )
    total_a = sum(sum(v) for v in theirs.values())
    total_b = sum(sum(v) for v in ours.values())
    print(
        f"all {len(draws)} draws: LPP code {total_a:.0f} s, lpp here {total_b:.1f} s, "
        f"{f'{total_a / total_b:.0f}x' if total_a > 0 else '-'}"
    )


if __name__ == "__main__":
    main()
