"""Drawing grids as RGB images, and writing rollouts as GIFs or PNG frames.

A grid image is its tokens' sprites (:mod:`twolip.games.sprites`) tiled by fancy indexing, which
is fast enough to render every step of a rollout.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from twolip.errors import InvalidSettingsError
from twolip.games.grids import Action, CodeGrid, as_cell
from twolip.games.rollout import Rollout
from twolip.games.sprites import CELL, GRID_LINE, Image, Sprite, draw_sprite

_OUTLINE = (255, 40, 210)


@cache
def _sheet(sprites: tuple[Sprite, ...], cell: int) -> Image:
    return np.stack([draw_sprite(s, cell) for s in sprites])


def render_codes(
    sprites: tuple[Sprite, ...], codes: Any, action: Action | None = None, cell: int = CELL
) -> Image:
    """RGB image (``uint8``, (H*cell) x (W*cell) x 3) of a code grid, code ``k`` drawn as
    ``sprites[k]``; ``action``'s cell outlined."""
    arr = np.asarray(codes)
    if arr.ndim != 2 or arr.size == 0 or arr.dtype.kind not in "iu":
        raise InvalidSettingsError(
            f"expected a non-empty 2-D integer code grid, got {arr.dtype} {arr.shape}"
        )
    if arr.min() < 0 or arr.max() >= len(sprites):
        raise InvalidSettingsError(f"codes must lie in 0..{len(sprites) - 1} (one per token)")
    h, w = arr.shape
    tiles = _sheet(tuple(sprites), cell)[arr]
    img: Image = tiles.transpose(0, 2, 1, 3, 4).reshape(h * cell, w * cell, 3)
    img[-1, :] = GRID_LINE
    img[:, -1] = GRID_LINE
    if action is not None:
        r, c = _cell(action)
        if not (0 <= r < h and 0 <= c < w):
            raise InvalidSettingsError(f"action {(r, c)} is off the {h}x{w} grid")
        y0, x0 = r * cell, c * cell
        box = img[y0 : y0 + cell, x0 : x0 + cell]
        box[:2, :] = _OUTLINE
        box[-2:, :] = _OUTLINE
        box[:, :2] = _OUTLINE
        box[:, -2:] = _OUTLINE
    return img


def _cell(action: Any) -> tuple[int, int]:
    """``action`` as ``(row, col)`` ints, as :meth:`Game.check_action` reads one, refused with
    the typed error rather than numpy's or int()'s."""
    cell = as_cell(action)
    if cell is None:
        raise InvalidSettingsError(f"expected an action (row, col) of two integers, got {action!r}")
    return cell


# --------------------------------------------------------------------------- rollouts
class Drawable(Protocol):
    """What drawing needs of a game: a picture of a code grid (every
    :class:`~twolip.games.base.Game`)."""

    def render(self, grid: Any, action: Action | None = None, cell: int = CELL) -> Image: ...


def render_rollout(game: Drawable, rollout: Rollout, cell: int = CELL) -> list[Image]:
    """One frame per state; each frame but the last outlines the click made from it."""
    states: list[CodeGrid] = rollout.states
    frames = [
        game.render(state, action, cell)
        for state, action in zip(states, rollout.actions, strict=False)
    ]
    if len(states) > len(rollout.actions):
        frames.append(game.render(states[-1], None, cell))
    return frames


def _check_frames(frames: Sequence[Image]) -> list[Image]:
    if len(frames) == 0:
        raise InvalidSettingsError("no frames to write")
    out = [np.asarray(f) for f in frames]
    shape = out[0].shape
    for i, f in enumerate(out):
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise InvalidSettingsError(
                f"frame {i}: expected a uint8 H x W x 3 image, got {f.dtype} {f.shape}"
            )
        if f.shape != shape:
            raise InvalidSettingsError(
                f"frame {i} is {f.shape}, frame 0 is {shape}; all frames must match"
            )
    return out


def save_gif(frames: Sequence[Image], path: str | Path, fps: float = 4.0) -> Path:
    """Write an animated, looping GIF (Pillow merges identical consecutive frames)."""
    from PIL import Image as PILImage

    if not fps > 0:
        raise InvalidSettingsError(f"fps must be positive, got {fps}")
    images = [PILImage.fromarray(f) for f in _check_frames(frames)]
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        out,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(10, round(1000 / fps)),
        loop=0,
    )
    return out


def save_frames_png(frames: Sequence[Image], folder: str | Path) -> list[Path]:
    """Write ``frame_0000.png``, ``frame_0001.png``, ... into ``folder`` (created if needed)."""
    from PIL import Image as PILImage

    checked = _check_frames(frames)
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, f in enumerate(checked):
        p = out / f"frame_{i:04d}.png"
        PILImage.fromarray(f).save(p, format="PNG")
        paths.append(p)
    return paths
