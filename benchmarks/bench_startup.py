"""What a command-line call costs beyond its work: ``twolip --help``, ``import twolip``, and a
whole ``twolip learn`` process against the same learning timed inside one process.

Targets: ``twolip --help`` at most 0.3 s; a ``twolip learn`` process at most 0.5 s more than
its learning. Each figure is the median of ``--repeats`` fresh processes. The last line is the
import of scikit-learn's trees alone (which import scipy.stats), a floor of every learning
process.

Run: python benchmarks/bench_startup.py [--task CheckmateTactic] [--demos 0 1] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def wall(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    return time.perf_counter() - t0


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
        process_s = statistics.median(wall(learn) for _ in runs)
    inner_s = statistics.median(inner_learning(args.task, args.demos) for _ in runs)
    sklearn_s = statistics.median(import_seconds("sklearn.tree") for _ in runs)
    print(f"python -c pass:        {bare_s:.3f} s")
    print(f"python -c import twolip: {import_s:.3f} s")
    print(f"twolip --help:         {help_s:.3f} s  (target 0.3 s)")
    print(f"twolip learn {args.task} --demos {demos}: {process_s:.3f} s as a process")
    print(f"  learning alone:      {inner_s:.3f} s")
    print(f"  the process adds:    {process_s - inner_s:.3f} s  (target 0.5 s)")
    print(f"  of which importing scikit-learn's trees: {sklearn_s:.3f} s")


if __name__ == "__main__":
    main()
