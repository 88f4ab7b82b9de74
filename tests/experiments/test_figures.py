"""Figures: whole-number ticks where the axis counts things, and no global backend switch."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from twolip.experiments import outputs

ROOT = Path(__file__).resolve().parents[2]


def _rows() -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for task in ("Chase", "TwoPileNim"):
        for n, rate in ((1, 0.2), (2, 0.5), (3, 0.6), (10, 1.0)):
            rows.append(
                {
                    "task": task,
                    "method": "guided",
                    "num_demos": n,
                    "seeds": 2,
                    "test_mean": rate,
                    "test_se": 0.05,
                    "features_mean": 10.0,
                }
            )
    return rows


def test_demonstration_axis_ticks_are_the_counts_run(tmp_path: Path) -> None:
    fig = outputs.plot_curves(_rows(), tmp_path / "fig.png", "test")
    assert (tmp_path / "fig.png").stat().st_size > 0
    for ax in fig.axes:
        assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2", "3", "10"]


def test_repair_round_axis_ticks_are_whole_numbers(tmp_path: Path) -> None:
    records = [
        {
            "status": "ok",
            "options": {"rounds": r},
            "train_rate": 0.5,
            "test_rate": 0.4,
            "generated_rate": 0.3,
            "mixed_buckets": 5 - r,
            "collision_pairs": 10 - r,
        }
        for r in range(4)
    ]
    fig = outputs.plot_rounds(records, tmp_path / "rounds.png")
    for ax in fig.axes:
        assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "1", "2", "3"]


def test_plotting_leaves_the_callers_backend_alone(tmp_path: Path) -> None:
    code = (
        "import sys, matplotlib\n"
        "matplotlib.use('pdf')\n"
        "from twolip.experiments import outputs\n"
        "from tests.experiments.test_figures import _rows\n"
        f"outputs.plot_curves(_rows(), __import__('pathlib').Path({str(tmp_path)!r}) / 'f.png')\n"
        "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)])}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert out.stdout.split() == ["pdf", "False"]
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
