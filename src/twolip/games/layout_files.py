"""Canonical layouts kept as text (``games/layouts/<task>.txt``): a ``= <id> <H>x<W>`` header
line starts each instance, then one row per line, one symbol per cell (the game's
:meth:`~twolip.games.Game.symbol`); lines starting with ``;`` are comments."""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources

import numpy as np

from twolip.games.grids import CodeGrid


def read_layouts(filename: str, code_of: Mapping[str, int]) -> tuple[CodeGrid, ...]:
    """The read-only grids of ``layouts/<filename>``, symbols read through ``code_of``."""
    text = (resources.files("twolip.games") / "layouts" / filename).read_text("utf-8")
    blocks: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if not line or line.startswith(";"):
            continue
        if line.startswith("= "):
            blocks.append((line, []))
        elif blocks:
            blocks[-1][1].append(line)
        else:
            raise RuntimeError(f"layouts/{filename}: a grid row comes before the first header")
    grids: list[CodeGrid] = []
    for header, rows in blocks:
        ident, size = header[2:].split()
        h, w = (int(x) for x in size.split("x"))
        try:
            arr = np.array([[code_of[ch] for ch in row] for row in rows], dtype=np.int8)
        except KeyError as exc:
            raise RuntimeError(
                f"layouts/{filename}: instance {ident}: unknown symbol {exc}"
            ) from None
        if int(ident) != len(grids) or arr.shape != (h, w):
            raise RuntimeError(f"layouts/{filename}: instance {ident} is malformed")
        arr.setflags(write=False)
        grids.append(arr)
    return tuple(grids)
