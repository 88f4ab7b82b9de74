"""Feature libraries written to hurt: programs that reach thousands of cells, priors that are
not log probabilities, ids with control characters, names built to collide, and names that
would reorder what the report shows."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from twolip.errors import FeatureFileError
from twolip.experiments.html import environment
from twolip.features.dsl.parser import MAX_REACH, parse_program
from twolip.features.library import Feature, FeatureLibrary
from twolip.features.readable import readable_names
from twolip.games import get_game

TOKENS = get_game("TwoPileNim").tokens
SOURCE = "def f(s, a):\n    return True"


def _nested_scans(depth: int, step: int) -> str:
    body = "cell_is_value('token')"
    for _ in range(depth):
        body = f"scanning(({step}, {step}), {body}, cell_is_value(None))"
    return f"at_action_cell({body})"


def test_a_program_reaching_past_the_largest_board_is_refused_before_it_is_compiled() -> None:
    """60 nested scans of 64 would pad every plane by 3840 cells (gigabytes per state)."""
    with pytest.raises(FeatureFileError, match="add up to 3840 cells, more than 64") as info:
        parse_program(_nested_scans(60, 64), TOKENS)
    assert len(str(info.value)) < 600, "the program is not repeated whole in its error"
    assert parse_program(_nested_scans(1, MAX_REACH), TOKENS)  # the largest board's side is fine
    with pytest.raises(FeatureFileError, match="add up to 65 cells"):
        parse_program(f"at_action_cell(shifted((1, 0), {_nested_scans(1, 64)[15:-1]}))", TOKENS)


def _library(tmp_path: Path, **changes: Any) -> Path:
    path = tmp_path / "lib.json"
    feature = {"id": "f1", "name": "n", "kind": "source", "source": SOURCE, **changes}
    path.write_text(json.dumps({"features": [feature]}))
    return path


@pytest.mark.parametrize("prior", [0.5, 1e308, "0", True])
def test_a_prior_that_is_not_a_log_probability_is_refused(tmp_path: Path, prior: Any) -> None:
    """A positive prior outweighs every likelihood: learning wrote weights of NaN with 1e308."""
    with pytest.raises(FeatureFileError, match="finite number <= 0"):
        FeatureLibrary.load(_library(tmp_path, log_prior=prior))
    assert FeatureLibrary.load(_library(tmp_path, log_prior=-3.5))[0].log_prior == -3.5


@pytest.mark.parametrize("bad_id", ["a\tb\nFAKE\tkept", "x\u202ey", "nul\x00"])
def test_an_id_with_control_or_formatting_characters_is_refused(
    tmp_path: Path, bad_id: str
) -> None:
    with pytest.raises(FeatureFileError, match="'id' must be printable"):
        FeatureLibrary.load(_library(tmp_path, id=bad_id))


def test_readable_names_stay_unique_when_a_name_imitates_another() -> None:
    features = [
        Feature("a", "x", "source", SOURCE),
        Feature("b", "x", "source", SOURCE),
        Feature("c", "x [b]", "source", SOURCE),
    ]
    names = readable_names(features, TOKENS)
    assert names[:2] == ["x [a]", "x [b]"] and len(set(names)) == 3


def test_the_report_shows_control_characters_and_bidi_overrides_as_escapes() -> None:
    page = environment().from_string("<p>{{ name }}</p>").render(name="red\x1b[31m\u202eevil\x00")
    assert page == "<p>red\\x1b[31m\\u202eevil\\x00</p>"
