"""What a command-line call costs beyond its work: ``twolip --help``, ``import twolip``, and a
whole ``twolip learn`` process against the same learning timed inside one process.

Targets: ``twolip --help`` at most 0.3 s; a ``twolip learn`` process at most 0.5 s more than
its learning. Each figure is the median of ``--repeats`` fresh processes; the learning is timed
both in other fresh processes and as each ``twolip learn`` process reports it (the steadier
figure: one process, no run-to-run noise). The last line is the
import of scikit-learn's trees alone (which import scipy.stats), a floor of every learning
process.

Run: python benchmarks/bench_startup.py [--task CheckmateTactic] [--demos 0 1] [--repeats 5]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def wall(argv: list[str]) -> float:
    return timed_process(argv)[0]


def timed_process(argv: list[str]) -> tuple[float, str]:
    """Wall seconds of a fresh process running ``argv``, and what it printed."""
    t0 = time.perf_counter()
    out = subprocess.run(argv, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0, out.stdout


def learn_overhead(argv: list[str]) -> tuple[float, float]:
    """A ``twolip learn`` process's wall seconds, and those beyond the learning it reports
    itself (``saved ... (N features, S s)``): the same process, so no run-to-run noise."""
    seconds, printed = timed_process(argv)
    found = re.search(r"features, ([0-9.]+) s\)", printed)
    if found is None:
        raise SystemExit(f"no learning time in the output of {' '.join(argv)}: {printed!r}")
    return seconds, seconds - float(found.group(1))


def timed_in_child(setup: str, work: str) -> float:
    """Seconds of the statement ``work`` in a fresh process, after ``setup`` (not counted)."""
    code = (
        f"import time\n{setup}\nt0 = time.perf_counter()\n{work}\nprint(time.perf_counter() - t0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def inner_learning(task: str, demos: list[int]) -> float:
    """Seconds of ``learn_policy`` alone, in a fresh process (imports not counted)."""
    return timed_in_child(
        "from twolip.pipeline import LearnSettings, learn_policy",
        f"learn_policy({task!r}, {demos!r}, LearnSettings()).policy.close()",
    )


def import_seconds(module: str) -> float:
    """Seconds to import ``module`` in a fresh process (the interpreter's start not counted)."""
    return timed_in_child("", f"import {module}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="CheckmateTactic")
    ap.add_argument("--demos", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    twolip = str(BIN / "twolip")
    runs = range(args.repeats)
    help_s = statistics.median(wall([twolip, "--help"]) for _ in runs)
    import_s = statistics.median(wall([sys.executable, "-c", "import twolip"]) for _ in runs)
    bare_s = statistics.median(wall([sys.executable, "-c", "pass"]) for _ in runs)
    demos = ",".join(map(str, args.demos))
    with tempfile.TemporaryDirectory() as folder:
        model = str(Path(folder) / "model.json")
        learn = [twolip, "learn", args.task, "--demos", demos, "--out", model, "--force", "-q"]
        timings = [learn_overhead(learn) for _ in runs]
        process_s = statistics.median(t for t, _ in timings)
        own_s = statistics.median(extra for _, extra in timings)
    inner_s = statistics.median(inner_learning(args.task, args.demos) for _ in runs)
    sklearn_s = statistics.median(import_seconds("sklearn.tree") for _ in runs)
    print(f"python -c pass:        {bare_s:.3f} s")
    print(f"python -c import twolip: {import_s:.3f} s")
    print(f"twolip --help:         {help_s:.3f} s  (target 0.3 s)")
    print(f"twolip learn {args.task} --demos {demos}: {process_s:.3f} s as a process")
    print(f"  learning alone:      {inner_s:.3f} s")
    print(f"  the process adds:    {process_s - inner_s:.3f} s  (target 0.5 s)")
    print(f"  beyond the learning the same process reports: {own_s:.3f} s")
    print(f"  of which importing scikit-learn's trees: {sklearn_s:.3f} s")


if __name__ == "__main__":
    main()
