"""What travels to the sandbox's workers: states and clicks packed into one compact batch, and
the length-prefixed frames every message is sent in."""

from __future__ import annotations

import pickle
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidActionError, InvalidGridError, InvalidSettingsError


# ------------------------------------------------------------------------------ batches
@dataclass(frozen=True)
class Batch:
    """The states and clicks of one evaluate call, in the compact form workers receive.

    Grids travel as a vocabulary of token strings plus ``int32`` codes (a pickle of object
    arrays is ten times slower), clicks as one ``(N, 2)`` array split by ``counts``.
    """

    vocab: list[str]
    codes: npt.NDArray[np.int32]
    shapes: npt.NDArray[np.int64]
    cells: npt.NDArray[np.int32]
    counts: npt.NDArray[np.int64]

    @property
    def total(self) -> int:
        return len(self.cells)

    def payload(self) -> bytes:
        body = (self.vocab, self.codes, self.shapes, self.cells, self.counts)
        return frame(pickle.dumps(("states", *body), protocol=5))


def prepare_batch(states: Sequence[Any], actions: Sequence[Any]) -> Batch:
    """Check the arguments of :meth:`FeatureSandbox.evaluate` and pack them."""
    if len(states) != len(actions):
        raise InvalidSettingsError(f"got {len(states)} states but {len(actions)} action arrays")
    grids: list[npt.NDArray[Any]] = []
    acts: list[npt.NDArray[Any]] = []
    for i, (state, act) in enumerate(zip(states, actions, strict=True)):
        grids.append(as_grid(state, f"states[{i}]"))
        a = np.asarray(act)
        if a.size == 0:
            a = np.zeros((0, 2), dtype=np.int64)
        elif a.ndim != 2 or a.shape[1] != 2 or a.dtype.kind not in "iu":
            raise InvalidActionError(
                f"actions[{i}]: expected an integer array of shape (k, 2), "
                f"got {a.dtype} of shape {a.shape}"
            )
        acts.append(a)
    shapes = np.array([g.shape for g in grids], dtype=np.int64).reshape(-1, 2)
    counts = np.array([len(a) for a in acts], dtype=np.int64)
    cells = np.concatenate(acts).astype(np.int64) if acts else np.zeros((0, 2), np.int64)
    limit = np.repeat(shapes, counts, axis=0)
    bad = (cells < 0).any(axis=1) | (cells >= limit).any(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        i = int(np.searchsorted(np.cumsum(counts), k, side="right"))
        (r, c), (h, w) = cells[k].tolist(), shapes[i].tolist()
        raise InvalidActionError(
            f"actions[{i}]: cell ({r}, {c}) is off the {h}x{w} grid of states[{i}]"
        )
    return pack(grids, shapes, cells.astype(np.int32), counts)


def as_grid(state: Any, what: str) -> npt.NDArray[Any]:
    arr = np.asarray(state)
    if arr.ndim != 2 or arr.size == 0:
        raise InvalidGridError(f"{what}: expected a non-empty 2-D grid, got shape {arr.shape}")
    if arr.dtype.kind not in "UO":
        raise InvalidGridError(
            f"{what}: expected token strings, got a {arr.dtype} array; "
            "decode integer codes with Game.decode first"
        )
    return arr


def pack(
    grids: list[npt.NDArray[Any]],
    shapes: npt.NDArray[np.int64],
    cells: npt.NDArray[np.int32],
    counts: npt.NDArray[np.int64],
) -> Batch:
    parts = [g.astype(object, copy=False).ravel() for g in grids]
    flat = np.concatenate(parts).tolist() if parts else []
    vocab = list(set(flat))
    for tok in vocab:
        if not isinstance(tok, str):
            raise InvalidGridError(
                f"expected grids of token strings, found {tok!r} ({type(tok).__name__})"
            )
    index = {tok: i for i, tok in enumerate(vocab)}
    codes = np.fromiter(map(index.__getitem__, flat), dtype=np.int32, count=len(flat))
    return Batch([str(tok) for tok in vocab], codes, shapes, cells, counts)


def check_sources(sources: Sequence[str]) -> None:
    if isinstance(sources, str):
        raise InvalidSettingsError("sources must be a sequence of source strings, got a single str")
    for i, src in enumerate(sources):
        if not isinstance(src, str):
            raise InvalidSettingsError(f"sources[{i}] is a {type(src).__name__}, expected a str")


def frame(body: bytes) -> bytes:
    return struct.pack(">Q", len(body)) + body
