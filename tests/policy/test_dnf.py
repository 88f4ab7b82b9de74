"""DNF rules: canonical form, evaluation against brute force, strings and JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twolip.errors import ModelFileError
from twolip.policy.dnf import DNF, FALSE, TRUE, RuleSet, evaluate_many


def random_dnf(rng: np.random.Generator, m: int) -> DNF:
    clauses = []
    for _ in range(int(rng.integers(0, 4))):
        k = int(rng.integers(0, 4))
        clauses.append(tuple((int(rng.integers(m)), bool(rng.integers(2))) for _ in range(k)))
    return DNF(tuple(clauses))


def brute_force(d: DNF, row: list[bool]) -> bool:
    return any(all(row[j] == p for j, p in clause) for clause in d.clauses)


def test_evaluate_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    for _ in range(300):
        m = int(rng.integers(1, 6))
        d = random_dnf(rng, m)
        X = rng.random((20, m)) < 0.5
        expected = [brute_force(d, row) for row in X.tolist()]
        assert d.evaluate(X).tolist() == expected


def test_evaluate_masks_matches_evaluate_on_cells() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        d = random_dnf(rng, 4)
        F = rng.random((4, 3, 5)) < 0.5
        rows = F.reshape(4, -1).T
        assert np.array_equal(d.evaluate_masks(F), d.evaluate(rows).reshape(3, 5))


def test_evaluate_many_matches_each_rule() -> None:
    rng = np.random.default_rng(2)
    dnfs = [random_dnf(rng, 5) for _ in range(40)]
    X = rng.random((30, 5)) < 0.5
    H = evaluate_many(dnfs, X)
    assert H.shape == (30, 40)
    for k, d in enumerate(dnfs):
        assert np.array_equal(H[:, k], d.evaluate(X))


def test_constants() -> None:
    X = np.zeros((3, 2), dtype=bool)
    assert FALSE.evaluate(X).tolist() == [False] * 3
    assert TRUE.evaluate(X).tolist() == [True] * 3
    assert FALSE.to_str([]) == "False"
    assert TRUE.to_str([]) == "True"
    assert (FALSE.complexity(), TRUE.complexity()) == (0.0, 1.0)
    assert FALSE.max_clause_len == 0


def test_canonical_form_makes_equal_rules_equal() -> None:
    a = DNF((((3, False), (0, True)), ((2, True),), ((0, True), (3, False), (0, True))))
    b = DNF((((2, True),), ((0, True), (3, False))))
    assert a == b
    assert hash(a) == hash(b)
    assert a.clauses == (((0, True), (3, False)), ((2, True),))
    assert len({a, b}) == 1


def test_contradictory_clause_is_dropped() -> None:
    assert DNF((((1, True), (1, False)),)) == FALSE
    assert DNF((((1, True), (1, False)), ((2, True),))) == DNF((((2, True),),))


def test_structure() -> None:
    d = DNF((((0, True), (3, False)), ((2, True),)))
    assert d.features == (0, 2, 3)
    assert (d.num_literals, d.num_clauses, d.max_clause_len) == (3, 2, 2)
    assert d.complexity() == 5.0


def test_remap_and_to_str() -> None:
    d = DNF((((1, True), (0, False)), ((2, True),)))
    names = ["a", "b", "c"]
    assert d.to_str(names) == "(not a and b) or (c)"
    r = d.remap([10, 11, 12])
    assert r.features == (10, 11, 12)
    X = np.random.default_rng(3).random((16, 3)) < 0.5
    wide = np.zeros((16, 13), dtype=bool)
    wide[:, 10:13] = X
    assert np.array_equal(r.evaluate(wide), d.evaluate(X))
    with pytest.raises(ValueError, match="mapping"):
        d.remap([0, 1])


def test_json_round_trip() -> None:
    rng = np.random.default_rng(4)
    for _ in range(100):
        d = random_dnf(rng, 6)
        data = json.loads(json.dumps(d.to_json()))
        assert DNF.from_json(data) == d
    assert DNF((((0, True), (3, False)),)).to_json() == [[[0, True], [3, False]]]
    assert TRUE.to_json() == [[]]
    assert FALSE.to_json() == []


@pytest.mark.parametrize(
    "data",
    [
        None,
        {"clauses": []},
        "f1",
        [[[0, True]], 3],
        [[[0]]],
        [[[0, True, 1]]],
        [[[-1, True]]],
        [[[1.0, True]]],
        [[[True, True]]],
        [[[0, 1]]],
        [[(0, True)]],
    ],
)
def test_malformed_json_is_refused(data: object) -> None:
    with pytest.raises(ModelFileError):
        DNF.from_json(data)


def test_bad_input_errors() -> None:
    d = DNF((((4, True),),))
    with pytest.raises(ValueError, match="feature 4"):
        d.evaluate(np.zeros((2, 3), dtype=bool))
    with pytest.raises(ValueError, match="2-D"):
        d.evaluate(np.zeros(5, dtype=bool))
    with pytest.raises(ValueError, match="literal"):
        DNF((((-1, True),),))
    with pytest.raises(ValueError, match="literal"):
        DNF((((0, 1),),))  # type: ignore[arg-type]


def test_evaluate_many_in_small_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    import twolip.policy.dnf as dnf_module

    rng = np.random.default_rng(5)
    dnfs = [random_dnf(rng, 7) for _ in range(60)]
    X = rng.random((45, 7)) < 0.5  # 45 rows: a partial last byte when packed
    want = evaluate_many(dnfs, X)
    monkeypatch.setattr(dnf_module, "_CHUNK_BYTES", 7)
    assert np.array_equal(evaluate_many(dnfs, X), want)


def test_empty_shapes() -> None:
    assert evaluate_many([], np.zeros((4, 2), dtype=bool)).shape == (4, 0)
    assert evaluate_many([TRUE, FALSE], np.zeros((0, 2), dtype=bool)).shape == (0, 2)
    assert TRUE.evaluate_masks(np.zeros((0, 2, 3), dtype=bool)).tolist() == [[True] * 3] * 2
    assert FALSE.evaluate(np.zeros((3, 0), dtype=bool)).tolist() == [False] * 3


def test_rule_set_on_a_column_subset() -> None:
    rng = np.random.default_rng(6)
    dnfs = [random_dnf(rng, 9) for _ in range(20)]
    X = rng.random((30, 9)) < 0.5
    rules = RuleSet(dnfs)
    used = rules.used.tolist()
    assert np.array_equal(rules.evaluate(X[:, used], features=used), rules.evaluate(X))
    wider = sorted({*used, 8})
    assert np.array_equal(rules.evaluate(X[:, wider], features=wider), rules.evaluate(X))
    if used:
        with pytest.raises(ValueError, match="do not include"):
            rules.evaluate(X[:, used[1:]], features=used[1:])
        with pytest.raises(ValueError, match="do not include"):
            rules.evaluate(X[:, :0], features=[])
