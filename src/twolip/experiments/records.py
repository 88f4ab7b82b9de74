"""Records computed elsewhere, loaded into a results folder (``twolip records import``).

``twolip unit '<json>'`` prints one record (one JSON object a line) wherever it runs: a batch
job, another machine. :func:`import_records` puts such records into ``DIR/results.sqlite``
beside those of local sweeps, so ``curves``/``ablate``/``transfer`` on that folder see them as
finished. An import is all or nothing: a record already in the folder (or twice in the input),
one that is not a unit's record (its unit, status or result fields not as ``twolip unit``
writes them), or one made under another settings version is refused with its file, line and
field, and then nothing is written.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from twolip import safe_io
from twolip.errors import InvalidSettingsError, TwolipError, UnknownTaskError
from twolip.experiments.sweep import ResultStore
from twolip.experiments.unit import Unit, settings_version
from twolip.settings_checks import (
    check_choice,
    check_integer,
    check_number,
    check_optional_integer,
)

UNIT_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Unit))
STATUSES = ("ok", "error")
"""The statuses a sweep writes (:func:`twolip.experiments.methods.run_unit`)."""
SPLITS = ("train", "test", "generated")


class RecordImportError(TwolipError, ValueError):
    """Records that cannot be imported; the message lists each with its file and line."""


@dataclass
class ImportResult:
    added: int
    files: int


def _read(path: Path) -> list[tuple[str, Any]]:
    """(where, parsed JSON) per non-blank line; ``-`` reads standard input."""
    where = "<stdin>" if str(path) == "-" else str(path)
    try:
        if where == "<stdin>":  # capped as a file is: standard input may never end
            text = safe_io.read_stream(sys.stdin.buffer, RecordImportError, "file of records")
        else:  # capped, and refuses a FIFO or a device instead of blocking on it
            text = safe_io.read_text(path, RecordImportError, "file of records")
    except (OSError, RecordImportError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise RecordImportError(
            f"cannot read {where}: {reason}; expected a file of records printed by `twolip unit`"
        ) from None
    out: list[tuple[str, Any]] = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:  # the guarded loader: deep nesting, NaN or huge numbers are one refused line
            out.append((f"{where}:{n}", safe_io.loads(line, RecordImportError, f"{where}:{n}")))
        except RecordImportError as exc:
            out.append((f"{where}:{n}", exc))
    return out


def _unit(record: Any) -> Unit:
    if not isinstance(record, dict):
        raise ValueError(f"expected a JSON object, got {type(record).__name__}")
    missing = [f for f in ("task", "method", "num_demos", "seed", "status") if f not in record]
    if missing:
        raise ValueError(f"not a unit's record: no {', '.join(missing)}")
    try:
        return Unit.from_json({k: record[k] for k in UNIT_FIELDS if k in record})
    except (TypeError, ValueError, UnknownTaskError) as exc:
        raise ValueError(f"not a unit's record: {exc}") from None


def _check_result(record: dict[str, Any], unit: Unit) -> None:
    """The result fields the tables and figures read, as ``run_unit`` writes them: a junk
    value would be stored and then crash (or skew) every later sweep over the folder."""

    def field(name: str) -> str:
        return f"field {name!r}"

    status = check_choice(field("status"), record["status"], STATUSES)
    if status == "error" and not isinstance(record.get("error"), str):
        raise InvalidSettingsError(f"an error record needs {field('error')} as text")
    if status == "ok":  # run_unit evaluates every ok unit: these are never absent
        wanted = ["train_rate", "test_rate", "learn_seconds"]
        wanted += ["generated_rate"] if unit.generated > 0 else []
        missing = [name for name in wanted if name not in record]
        if missing:
            raise InvalidSettingsError(f"an ok record needs field(s) {', '.join(missing)}")
    for split in SPLITS:
        for name in (f"{split}_rate", f"{split}_abstain_rate"):
            if name in record:
                check_number(field(name), record[name], 0, 1, high_open=False)
        for name in (f"{split}_success", f"{split}_total", f"{split}_feature_failures"):
            if name in record:
                check_integer(field(name), record[name], 0)
        if record.get(f"{split}_success", 0) > record.get(f"{split}_total", math.inf):
            raise InvalidSettingsError(f"{field(split + '_success')} exceeds {split}_total")
    for name in ("features", "repair_rounds"):
        if name in record:
            check_optional_integer(field(name), record[name], 0)
    for name in ("mixed_buckets", "collision_pairs"):
        if name in record:
            check_integer(field(name), record[name], 0)
    for name in ("learn_seconds", "eval_seconds"):
        if name in record:
            check_number(field(name), record[name], 0)


def import_records(paths: list[Path], out_dir: Path) -> ImportResult:
    """Add every record of ``paths`` to ``out_dir``'s store, or none (see the module doc)."""
    version = settings_version()
    store = ResultStore(out_dir / "results.sqlite")
    done = store.done()  # creates nothing: a refused import leaves no folder or file behind
    seen: dict[str, str] = {}
    accepted: list[tuple[Unit, dict[str, Any]]] = []
    problems: list[str] = []
    for path in paths:
        for where, record in _read(path):
            if isinstance(record, Exception):
                problems.append(str(record))  # it names the file and line
                continue
            try:
                unit = _unit(record)
                _check_result(record, unit)
            except ValueError as exc:  # InvalidSettingsError is one
                problems.append(f"{where}: {exc}; expected a record as `twolip unit` prints it")
                continue
            theirs = record.get("settings_version")
            if theirs != version:
                problems.append(
                    f"{where}: made under settings version {theirs or '(none recorded)'}, "
                    f"this twolip is {version}; rerun the unit with this version"
                )
            elif unit.key in done:
                problems.append(f"{where}: duplicate, {out_dir} already has unit {unit.key}")
            elif unit.key in seen:
                problems.append(f"{where}: duplicate of {seen[unit.key]}")
            else:
                seen[unit.key] = where
                accepted.append((unit, record))
    if problems:
        shown = "; ".join(problems[:5])
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise RecordImportError(
            f"nothing imported into {out_dir}: {len(problems)} record(s) refused: {shown}{more}"
        )
    for unit, record in accepted:  # the unit's fields as the unit has them ([1, 2] is 1.0, 2.0)
        store.put(unit, {**record, **unit.to_json()})
    return ImportResult(added=len(accepted), files=len(paths))
