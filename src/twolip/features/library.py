"""Feature libraries: Boolean state-action features of two kinds behind one interface.

``source`` features are untrusted Python ``def f(s, a): ...`` (what an LLM or a user writes);
``dsl`` features are programs of the built-in grammar. A library file is JSON
``{"features": [{"id", "name", "source", "description"?, "kind"?, "origin"?}]}``, the paper's
output format (Appendix E) with optional extras. Loading one never executes code: sources are
only parsed, and run later inside the sandbox.
"""

from __future__ import annotations

import json
import math
import unicodedata
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from twolip import safe_io
from twolip.errors import FeatureFileError
from twolip.features.dsl.parser import parse_program
from twolip.features.dsl.syntax import clicked_cell_test
from twolip.features.source_parse import source_node_count

FeatureKind = Literal["dsl", "source"]
DSL_ROOTS = ("at_action_cell(", "at_cell_with_value(", "any_rotation(", "any_mirror(", "both(")
"""How a DSL program's text starts; anything else without a ``kind`` is Python source."""

SOURCE_PRIOR_PER_NODE = 0.1
"""Size-based log prior of a source feature: -0.1 per AST node (a 100-node feature: -10)."""


@dataclass(frozen=True)
class Feature:
    """One Boolean feature. ``source`` is Python for ``kind="source"``, program text for ``"dsl"``."""

    id: str
    name: str
    kind: FeatureKind
    source: str
    description: str = ""
    origin: str = "initial"
    """Where it came from: ``initial``, ``repair-<k>``, ``dsl``, ``guided-<k>``, ``user``..."""
    log_prior: float | None = None
    """Log prior; None until known (:func:`twolip.features.engine.with_prior` fills it in: a DSL
    program's from the grammar, a source feature's from its size). 0.0 is a prior like any other."""

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "kind": self.kind,
            "source": self.source,
            "description": self.description,
            "origin": self.origin,
            "log_prior": self.log_prior,
        }


def source_log_prior(source: str) -> float:
    """The size-based prior of a Python feature (parse only, never executed); ``-inf`` for a
    source that does not parse safely (the sandbox's check then refuses it with the reason)."""
    nodes = source_node_count(source)
    if nodes is None:
        return float("-inf")
    return -SOURCE_PRIOR_PER_NODE * nodes


def inferred_kind(source: str) -> FeatureKind:
    """The kind of a feature given without one: a program if its text starts as one does. The
    library and the model file's check both read it here, so they never disagree."""
    return "dsl" if source.lstrip().startswith(DSL_ROOTS) else "source"


def dsl_feature(program_text: str, log_prior: float, index: int, origin: str = "dsl") -> Feature:
    """A DSL program as a library feature."""
    return Feature(
        id=f"p{index}",
        name=program_text,
        kind="dsl",
        source=program_text,
        origin=origin,
        log_prior=log_prior,
    )


def click_token_columns(library: Sequence[Feature], tokens: Sequence[str]) -> list[int]:
    """Positions of the library's DSL features "the clicked cell holds token t" (the first one
    per token): mutually exclusive tests of what is clicked."""
    seen: set[str] = set()
    out = []
    for i, feature in enumerate(library):
        if feature.kind != "dsl":
            continue
        try:
            test = clicked_cell_test(parse_program(feature.source.strip(), tokens).tree)
        except FeatureFileError:
            continue
        if test is not None and test.value is not None and test.value not in seen:
            seen.add(test.value)
            out.append(i)
    return out


class FeatureLibrary(Sequence[Feature]):
    """An ordered set of features with unique ids (order = prior order for particle proposals)."""

    def __init__(self, features: Sequence[Feature] = ()) -> None:
        self._features: list[Feature] = []
        self._ids: set[str] = set()
        for f in features:
            self.add(f)

    def add(self, feature: Feature) -> None:
        if feature.id in self._ids:
            raise FeatureFileError(f"duplicate feature id {feature.id!r}; ids must be unique")
        self._features.append(feature)
        self._ids.add(feature.id)

    def __len__(self) -> int:
        return len(self._features)

    def __getitem__(self, i: int) -> Feature:  # type: ignore[override]
        return self._features[i]

    def __iter__(self) -> Iterator[Feature]:
        return iter(self._features)

    def subset(self, indices: Sequence[int]) -> FeatureLibrary:
        return FeatureLibrary([self._features[i] for i in indices])

    def to_json(self) -> dict[str, Any]:
        return {"features": [f.to_json() for f in self._features]}

    def save(self, path: str | Path) -> None:
        text = json.dumps(safe_io.finite(self.to_json()), indent=2, allow_nan=False)
        safe_io.write_text(path, text + "\n", "feature library")  # a -inf prior is null

    @classmethod
    def from_json(cls, data: Any, where: str = "feature library") -> FeatureLibrary:
        if not isinstance(data, dict) or not isinstance(data.get("features"), list):
            raise FeatureFileError(
                f'{where}: expected a JSON object {{"features": [{{"id", "name", "source"}}, ...]}}'
            )
        lib = cls()
        for pos, item in enumerate(data["features"]):
            feature = _feature_from_json(item, f"{where}: feature #{pos}")
            try:
                lib.add(feature)
            except FeatureFileError as exc:
                raise FeatureFileError(f"{where}: feature #{pos}: {exc}") from None
        return lib

    @classmethod
    def load(cls, path: str | Path) -> FeatureLibrary:
        data = safe_io.load(path, FeatureFileError, "feature library file")
        library = cls.from_json(data, str(path))
        if not library:  # else learning ends in "every feature was constant ..." for nothing
            raise FeatureFileError(
                f'{path}: the library holds no features; expected {{"features": [{{"id", "name", '
                '"source"}, ...]} with at least one feature'
            )
        return library


def _is_log_probability(value: Any) -> bool:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    try:
        return -math.inf < float(value) <= 0
    except OverflowError:  # an integer of hundreds of digits
        return False


def _feature_from_json(item: Any, where: str) -> Feature:
    if not isinstance(item, dict):
        raise FeatureFileError(f"{where}: expected an object with 'id', 'name' and 'source'")
    for key in ("id", "source"):
        if not isinstance(item.get(key), str) or not item[key].strip():
            raise FeatureFileError(f"{where}: {key!r} must be a non-empty string")
    if any(unicodedata.category(ch) in ("Cc", "Cf") for ch in item["id"]):
        raise FeatureFileError(  # an id is a key in tables and rules: a tab would forge a row
            f"{where}: 'id' must be printable text, got {item['id']!r:.80} (it holds a control "
            "or formatting character)"
        )
    raw_kind = item.get("kind")
    if raw_kind is None:
        raw_kind = inferred_kind(item["source"])
    if raw_kind not in ("dsl", "source"):
        raise FeatureFileError(f"{where}: 'kind' must be 'dsl' or 'source', got {raw_kind!r}")
    kind: FeatureKind = "dsl" if raw_kind == "dsl" else "source"
    name = item.get("name", item["id"])
    if not isinstance(name, str):
        raise FeatureFileError(f"{where}: 'name' must be a string")
    log_prior = item.get("log_prior")
    if log_prior is None:
        log_prior = source_log_prior(item["source"]) if kind == "source" else None
    elif not _is_log_probability(log_prior):
        raise FeatureFileError(  # a positive prior would outweigh any likelihood (and overflow)
            f"{where}: 'log_prior' must be a finite number <= 0 (a log probability), got "
            f"{log_prior!r:.40}"
        )
    return Feature(
        id=item["id"],
        name=name,
        kind=kind,
        source=item["source"],
        description=str(item.get("description", "")),
        origin=str(item.get("origin", "user")),
        log_prior=None if log_prior is None else float(log_prior),
    )
