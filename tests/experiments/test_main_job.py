"""``run_main_job`` (``twolip run``): what its evaluations record."""

from __future__ import annotations

from pathlib import Path

from twolip.experiments.main_job import run_main_job
from twolip.pipeline import LearnSettings


def test_main_job_measures_abstention_on_every_split(tmp_path: Path) -> None:
    """A learned rule policy can abstain: each report counts it (its JSON says null if not)."""
    settings = LearnSettings(proposer="dsl", programs=60, workers=1)
    result = run_main_job("TwoPileNim", [0], settings, seed=0, out_dir=tmp_path, generated=1)
    assert [e.abstention_measured for e in result.evaluations] == [True, True, True]
    for report in result.evaluations:
        assert isinstance(report.to_json()["abstain_rate"], float)
