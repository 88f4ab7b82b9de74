"""JSON instance files: ``{"task": ..., "instances": [{"id": 0, "grid": [[...], ...]}, ...]}``.

Loading checks everything a later step relies on, and every error names the file, the instance
and the problem, so the command line can print it without a traceback.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path
from typing import Any

from twolip import safe_io
from twolip.errors import InstanceFileError, InvalidSettingsError, TwolipError
from twolip.games.grids import CodeGrid, TokenGrid


@dataclass
class InstanceSet:
    """The instances of one task read from a file: ids and token grids, in file order."""

    task: str
    ids: list[int]
    grids: list[TokenGrid]
    codes: list[CodeGrid]


def load_instances(path: str | Path) -> InstanceSet:
    """Read and validate an instance file."""
    from twolip.games import get_game, task_names

    p = Path(path)
    data = safe_io.load(p, InstanceFileError, "instance file")
    if not isinstance(data, dict):
        raise InstanceFileError(
            f"{p}: expected a JSON object with keys 'task' and 'instances', got {type(data).__name__}"
        )
    task = data.get("task")
    known = task_names()
    if task not in known:
        raise InstanceFileError(
            f"{p}: unknown task {task!r}; expected one of {', '.join(known)} (a game of your "
            "own must be registered, e.g. by installing its package)"
        )
    instances = data.get("instances")
    if not isinstance(instances, list) or not instances:
        raise InstanceFileError(
            f"{p}: 'instances' must be a non-empty list of {{'id', 'grid'}} objects"
        )
    game = get_game(task)
    ids: list[int] = []
    codes: list[CodeGrid] = []
    for pos, inst in enumerate(instances):
        where = f"{p}: instance #{pos}"
        if not isinstance(inst, dict) or "grid" not in inst:
            raise InstanceFileError(f"{where}: expected an object with a 'grid' (and an 'id')")
        inst_id = inst.get("id", pos)
        if not isinstance(inst_id, int) or isinstance(inst_id, bool) or inst_id < 0:
            raise InstanceFileError(f"{where}: 'id' must be an integer >= 0, got {inst_id!r}")
        if inst_id in ids:
            raise InstanceFileError(f"{where}: duplicate id {inst_id}; ids must be unique")
        where = f"{p}: instance id {inst_id}"
        try:
            codes.append(game.validate(inst["grid"]))
        except TwolipError as exc:
            raise InstanceFileError(f"{where}: {exc}") from None
        ids.append(inst_id)
    return InstanceSet(task=task, ids=ids, grids=[game.decode(c) for c in codes], codes=codes)


def save_instances(
    path: str | Path,
    task: str,
    grids: Iterable[Any],
    ids: Sequence[int] | None = None,
    *,
    about: dict[str, Any] | None = None,
) -> None:
    """Write ``grids`` (token grids) of ``task`` as an instance file, after validating them;
    ``about`` (e.g. the generator's seed and scale) is written beside them, so the file says
    how to make it again (the loader reads only the task and the instances)."""
    from twolip.games import get_game

    game = get_game(task)
    if isinstance(grids, str | bytes) or not isinstance(grids, Iterable):
        raise InvalidSettingsError(
            f"grids must be a list (or any iterable) of token grids, got {type(grids).__name__}"
        )
    grids = list(grids)  # a generator has no len() and is read once
    ids = list(range(len(grids))) if ids is None else list(ids)
    if len(ids) != len(grids):
        raise InvalidSettingsError(f"got {len(grids)} grids but {len(ids)} ids")
    if not grids:
        raise InvalidSettingsError("an instance file needs at least one grid, got none")
    # What load_instances accepts, so every file written here loads again.
    bad = [i for i in ids if not isinstance(i, Integral) or isinstance(i, bool) or i < 0]
    if bad:
        raise InvalidSettingsError(f"instance ids must be integers >= 0, got {bad[0]!r}")
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InvalidSettingsError(f"instance ids must be unique, got {dup} more than once")
    records = []
    for inst_id, grid in zip(ids, grids, strict=True):
        codes = game.validate(grid)
        records.append({"id": int(inst_id), "grid": game.decode(codes).tolist()})
    head: dict[str, Any] = {"task": task, **({"about": about} if about else {})}
    try:  # strict JSON, as the loader reads it; a numpy number in about is written as one
        text = json.dumps(
            {**head, "instances": records},
            indent=None,
            allow_nan=False,
            default=safe_io.json_default,
        )
    except (TypeError, ValueError) as exc:
        raise InvalidSettingsError(
            f"about must hold JSON values (strings, finite numbers, lists, objects with string "
            f"keys), got {about!r:.100}: {exc}"
        ) from None
    text += "\n"
    if len(text) > safe_io.MAX_FILE_BYTES:  # ASCII (json escapes the rest): chars are bytes
        raise InvalidSettingsError(_too_large(task, records, len(text)))
    safe_io.write_text(path, text, "instance file")


def _too_large(task: str, records: list[dict[str, Any]], size: int) -> str:
    """Why a file of ``records`` is not written: load_instances would refuse it as too large;
    says how many of the first records fit."""
    limit = safe_io.MAX_FILE_BYTES
    used = len(json.dumps({"task": task, "instances": []})) + 1
    fit = 0
    for k, record in enumerate(records):
        used += len(json.dumps(record)) + (2 if k else 0)  # ", " between records
        if used > limit:
            break
        fit = k + 1
    return (
        f"{len(records)} instances make a {size}-byte instance file, more than the {limit}-byte "
        f"limit twolip reads; expected at most {fit} instances of this size per file: ask for "
        "fewer, or split the request over several files (another --seed for each)"
    )
