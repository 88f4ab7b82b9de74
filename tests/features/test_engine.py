"""Priors the engine fills in: only a missing one (None or NaN) is replaced; 0.0 is a prior."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
import pytest

from twolip.features.dsl.parser import parse_program
from twolip.features.engine import SLOW_FAILURES_ALLOWED, FeatureEngine, with_prior
from twolip.features.library import Feature, FeatureLibrary, source_log_prior
from twolip.features.sandbox import FeatureOutcome
from twolip.features.workers import SandboxLimits
from twolip.games import get_game

NIM = get_game("TwoPileNim")
TEXT = "at_action_cell(cell_is_value('token'))"
SOURCE = "def f(s, a):\n    return s[a[0]][a[1]] == 'token'"


def test_a_missing_dsl_prior_comes_from_the_grammar() -> None:
    for missing in (None, math.nan):
        f = with_prior(Feature("p1", TEXT, "dsl", TEXT, log_prior=missing), NIM)
        assert f.log_prior == parse_program(TEXT, NIM.tokens).log_prior < 0


def test_a_zero_prior_is_kept() -> None:
    assert with_prior(Feature("p1", TEXT, "dsl", TEXT, log_prior=0.0), NIM).log_prior == 0.0
    assert with_prior(Feature("f1", "f", "source", SOURCE, log_prior=0.0), NIM).log_prior == 0.0


def test_a_missing_source_prior_comes_from_its_size() -> None:
    f = with_prior(Feature("f1", "f", "source", SOURCE), NIM)
    assert f.log_prior == source_log_prior(SOURCE) < 0


def test_library_files_keep_an_explicit_zero_prior() -> None:
    lib = FeatureLibrary.from_json(
        {"features": [{"id": "p1", "source": TEXT, "log_prior": 0.0}, {"id": "p2", "source": TEXT}]}
    )
    assert lib[0].log_prior == 0.0 and lib[1].log_prior is None


# --- a feature that keeps timing out at test time is given up --------------------------------

SPIN = "def f(s, a):\n    while True:\n        pass\n"
RAISES = "def f(s, a):\n    return 1 // 0 == 0\n"


def _counting(engine: FeatureEngine) -> list[list[str]]:
    """Record the sources each sandbox call of ``engine`` is given."""
    calls: list[list[str]] = []
    real = engine._sandbox.evaluate_grid

    def spy(sources: Sequence[str], grid: np.ndarray) -> list[FeatureOutcome]:
        calls.append(list(sources))
        return real(sources, grid)

    engine._sandbox.evaluate_grid = spy  # type: ignore[method-assign]
    return calls


def test_a_feature_that_keeps_timing_out_is_dropped(caplog: pytest.LogCaptureFixture) -> None:
    library = FeatureLibrary(
        [Feature("spin", "spins", "source", SPIN), Feature("good", "token", "source", SOURCE)]
    )
    state = NIM.canonical_codes()[0]
    limits = SandboxLimits(memory_mb=256, wall_seconds_per_feature=0.3)
    with FeatureEngine(NIM, library, limits=limits, workers=1) as engine:
        calls = _counting(engine)
        with caplog.at_level(logging.WARNING, logger="twolip"):
            masks = [engine.masks(state) for _ in range(SLOW_FAILURES_ALLOWED + 3)]
    assert [len(c) for c in calls] == [2] * SLOW_FAILURES_ALLOWED + [1] * 3
    assert all(c == [SOURCE] for c in calls[SLOW_FAILURES_ALLOWED:])
    assert all(not m[0].any() for m in masks)  # the dropped feature reads False
    expected = NIM.decode(state) == "token"
    assert all((m[1] == expected).all() for m in masks)  # the good one still runs
    assert engine.failures == SLOW_FAILURES_ALLOWED + 3  # every state it did not vote on
    assert engine.first_failure is not None and "timed out" in engine.first_failure
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "feature spin (spins)" in warnings[0]


def test_a_feature_that_fails_fast_is_still_run_on_every_state() -> None:
    library = FeatureLibrary([Feature("bad", "divides", "source", RAISES)])
    state = NIM.canonical_codes()[0]
    with FeatureEngine(NIM, library, limits=SandboxLimits(memory_mb=256), workers=1) as engine:
        calls = _counting(engine)
        for _ in range(SLOW_FAILURES_ALLOWED + 2):
            engine.masks(state)
    assert len(calls) == SLOW_FAILURES_ALLOWED + 2 and not engine.dropped
    assert engine.failures == SLOW_FAILURES_ALLOWED + 2


def test_features_queued_behind_a_spent_call_budget_are_never_dropped() -> None:
    """When a batch's whole budget is spent, the feature that was running pays for it; those
    still queued never ran, say nothing about their own cost, and keep being run."""
    library = FeatureLibrary(
        [Feature("spin", "spins", "source", SPIN), Feature("good", "token", "source", SOURCE)]
    )
    state = NIM.canonical_codes()[0]
    limits = SandboxLimits(memory_mb=256, wall_seconds_per_feature=2.0, wall_seconds_per_call=0.4)
    with FeatureEngine(NIM, library, limits=limits, workers=1) as engine:
        for _ in range(SLOW_FAILURES_ALLOWED + 1):
            engine.masks(state)
    assert [engine.library[i].id for i in sorted(engine.dropped)] == ["spin"]


def test_a_feature_refused_by_the_static_check_counts_as_a_failure() -> None:
    """It is False on every state without running; the evaluation's warning reads the count."""
    evil = "def f(s, a):\n    import os\n    return True\n"
    library = FeatureLibrary([Feature("evil", "imports", "source", evil)])
    state = NIM.canonical_codes()[0]
    with FeatureEngine(NIM, library, workers=1) as engine:
        calls = _counting(engine)
        masks = [engine.masks(state) for _ in range(2)]
    assert calls == [] and not any(m.any() for m in masks)
    assert engine.failures == 2
    assert engine.first_failure is not None and engine.first_failure.startswith("evil: ")
    assert "import" in engine.first_failure
