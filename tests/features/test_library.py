"""Feature library files: loading never runs code, and every problem is named."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from twolip.errors import FeatureFileError
from twolip.features.filtering import filter_features
from twolip.features.library import Feature, FeatureLibrary, source_log_prior
from twolip.induction.loop import Refusal

GOOD = "def f(s, a):\n    r, c = int(a[0]), int(a[1])\n    return s[r][c] == 'empty'\n"


def test_round_trip(tmp_path: Path) -> None:
    lib = FeatureLibrary(
        [
            Feature("f1", "is empty", "source", GOOD, "clicked cell is empty", log_prior=-3.0),
            Feature(
                "p2",
                "at_action_cell(cell_is_value('empty'))",
                "dsl",
                "at_action_cell(cell_is_value('empty'))",
                log_prior=-1.5,
            ),
        ]
    )
    path = tmp_path / "lib.json"
    lib.save(path)
    back = FeatureLibrary.load(path)
    assert list(back) == list(lib)


def test_a_feature_and_a_refusal_write_every_field() -> None:
    feature = Feature("f1", "n", "source", GOOD, "d", origin="user", log_prior=-2.0)
    refusal = Refusal("initial", "f1", "n", "constant", "constant on every example")
    assert feature.to_json() == asdict(feature)
    assert list(feature.to_json()) == list(asdict(feature))
    assert refusal.to_json() == asdict(refusal)
    assert list(refusal.to_json()) == list(asdict(refusal))


def test_loading_never_executes_code(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    evil = f"import os\nos.system('touch {marker}')\ndef f(s, a):\n    return True\n"
    path = tmp_path / "lib.json"
    path.write_text(json.dumps({"features": [{"id": "f1", "name": "x", "source": evil}]}))
    lib = FeatureLibrary.load(path)
    assert lib[0].kind == "source"
    assert not marker.exists()


def test_kind_is_inferred_and_prior_is_size_based() -> None:
    lib = FeatureLibrary.from_json({"features": [{"id": "f1", "name": "n", "source": GOOD}]})
    assert lib[0].kind == "source"
    assert lib[0].log_prior == pytest.approx(source_log_prior(GOOD))
    assert lib[0].log_prior < 0
    longer = GOOD.replace("== 'empty'", "== 'empty' and s[r][c] != 'wall'")
    assert source_log_prior(longer) < source_log_prior(GOOD)


@pytest.mark.parametrize(
    "program",
    [
        "at_action_cell(cell_is_value('empty'))",
        "at_cell_with_value('wall', cell_is_value('wall'))",
        "any_rotation(at_action_cell(shifted((-1, 0), cell_is_value('wall'))))",
        " any_mirror(at_action_cell(shifted((0, 1), cell_is_value('wall'))))",
        "both(at_action_cell(cell_is_value('empty')), at_cell_with_value('wall', "
        "cell_is_value('wall')))",
    ],
)
def test_every_dsl_root_is_read_as_a_program_without_a_kind(program: str) -> None:
    lib = FeatureLibrary.from_json({"features": [{"id": "p1", "source": program}]})
    assert lib[0].kind == "dsl"


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "not JSON"),
        ("[]", "expected a JSON object"),
        ('{"features": [1]}', "feature #0"),
        ('{"features": [{"id": "f1"}]}', "'source' must be"),
        ('{"features": [{"id": "f1", "source": "x", "kind": "lisp"}]}', "'kind'"),
        (
            '{"features": [{"id": "f1", "source": "def f(s,a): return 1"},'
            ' {"id": "f1", "source": "def g(s,a): return 1"}]}',
            "duplicate feature id",
        ),
    ],
)
def test_bad_files_are_named(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(FeatureFileError, match=match) as info:
        FeatureLibrary.load(path)
    assert str(path) in str(info.value)


def test_missing_file() -> None:
    with pytest.raises(FeatureFileError, match="no such"):
        FeatureLibrary.load("/nonexistent/lib.json")


def test_filter_verdicts() -> None:
    lib = FeatureLibrary([Feature(f"f{i}", f"f{i}", "source", GOOD) for i in range(1, 6)])
    X = np.array(
        [
            [1, 0, 1, 1, 0],
            [0, 0, 1, 0, 0],
            [1, 0, 1, 1, 1],
        ],
        dtype=bool,
    )
    errors = [None, None, None, None, "raised ValueError at state 0"]
    kept, verdicts = filter_features(lib, X, errors)
    assert kept == [0]
    reasons = {v.feature_id: (v.kept, v.reason) for v in verdicts}
    assert reasons["f1"][0]
    assert reasons["f2"] == (False, "constant: always False on the 3 examples")
    assert reasons["f3"] == (False, "constant: always True on the 3 examples")
    assert reasons["f4"] == (False, "duplicates f1 on the dataset")
    assert reasons["f5"] == (False, "raised ValueError at state 0")
    kept2, verdicts2 = filter_features(lib.subset([3]), X[:, [3]], [None], existing=X[:, [0]])
    assert kept2 == [] and "duplicates existing column 0" in verdicts2[0].reason
