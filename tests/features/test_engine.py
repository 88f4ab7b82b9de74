"""Priors the engine fills in: only a missing one (None or NaN) is replaced; 0.0 is a prior."""

from __future__ import annotations

import math

from twolip.features.dsl.parser import parse_program
from twolip.features.engine import with_prior
from twolip.features.library import Feature, FeatureLibrary, source_log_prior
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
