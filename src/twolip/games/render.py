"""Drawing grids as RGB images, and writing rollouts as GIFs or PNG frames.

Every token has one sprite, drawn here with numpy (no image assets): a background colour and a
simple shape, anti-aliased by supersampling. Styles are keyed by token name, so every task that
uses a token draws it the same way. A grid image is the sprites tiled by fancy indexing, which is
fast enough to render every step of a rollout.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError
from twolip.games.grids import Action, as_cell
from twolip.games.rollout import Rollout

Image = npt.NDArray[np.uint8]
Mask = Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.bool_]]

CELL = 24
"""Side of one cell in pixels."""
_SUPER = 4
_GRID_LINE = (150, 150, 150)
_OUTLINE = (255, 40, 210)
_HIGHLIGHT = "#ffd21f"
_BOARD = "#e9dcc0"
_LIGHT = "#f4f1e8"


def _rgb(hex_colour: str) -> npt.NDArray[np.float64]:
    h = hex_colour.lstrip("#")
    return np.array([int(h[i : i + 2], 16) for i in (0, 2, 4)], dtype=np.float64)


# --------------------------------------------------------------------------- shapes
# A shape is a predicate on point coordinates (x right, y down, the cell spans [-1, 1]).
def _circle(cx: float, cy: float, r: float) -> Mask:
    return lambda x, y: (x - cx) ** 2 + (y - cy) ** 2 <= r * r


def _ellipse(cx: float, cy: float, rx: float, ry: float) -> Mask:
    return lambda x, y: ((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2 <= 1.0


def _ring(cx: float, cy: float, r_out: float, r_in: float) -> Mask:
    return lambda x, y: (
        (r_in * r_in < (x - cx) ** 2 + (y - cy) ** 2)
        & ((x - cx) ** 2 + (y - cy) ** 2 <= r_out * r_out)
    )


def _square(r: float) -> Mask:
    return lambda x, y: np.maximum(np.abs(x), np.abs(y)) <= r


def _diamond(r: float) -> Mask:
    return lambda x, y: np.abs(x) + np.abs(y) <= r


def _polygon(points: Sequence[tuple[float, float]]) -> Mask:
    """Even-odd point-in-polygon test, vectorised over the points."""
    pts = list(points)

    def inside(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        result = np.zeros(x.shape, dtype=bool)
        for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
            if y0 == y1:
                continue
            crosses = (y0 > y) != (y1 > y)
            x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            result ^= crosses & (x < x_at)
        return result

    return inside


def _union(*masks: Mask) -> Mask:
    def inside(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        out = np.zeros(x.shape, dtype=bool)
        for m in masks:
            out |= m(x, y)
        return out

    return inside


def _scaled(mask: Mask, s: float, cx: float = 0.0, cy: float = 0.0) -> Mask:
    """``mask`` shrunk (s < 1) or grown about (cx, cy), for outlines."""
    return lambda x, y: mask(cx + (x - cx) / s, cy + (y - cy) / s)


def _rotated(mask: Mask, quarter_turns: int) -> Mask:
    """``mask`` turned clockwise on screen; exact on the pixel grid (which is symmetric)."""
    if quarter_turns % 4 == 0:
        return mask
    return _rotated(lambda x, y: mask(y, -x), quarter_turns - 1)


def _star(r_out: float, r_in: float, cy: float = 0.05) -> Mask:
    angles = -np.pi / 2 + np.arange(10) * np.pi / 5
    radii = np.where(np.arange(10) % 2 == 0, r_out, r_in)
    return _polygon(
        [
            (float(r * np.cos(a)), float(cy + r * np.sin(a)))
            for a, r in zip(angles, radii, strict=True)
        ]
    )


_CROWN = _polygon(
    [
        (-0.62, 0.55),
        (-0.68, -0.45),
        (-0.32, -0.05),
        (0.0, -0.62),
        (0.32, -0.05),
        (0.68, -0.45),
        (0.62, 0.55),
    ]
)
_CORONET = _union(
    _polygon(
        [
            (-0.55, 0.55),
            (-0.7, -0.25),
            (-0.35, 0.1),
            (0.0, -0.35),
            (0.35, 0.1),
            (0.7, -0.25),
            (0.55, 0.55),
        ]
    ),
    _circle(-0.7, -0.33, 0.13),
    _circle(0.0, -0.45, 0.13),
    _circle(0.7, -0.33, 0.13),
)
_ARROW_RIGHT = _union(
    _polygon([(-0.6, -0.15), (0.05, -0.15), (0.05, 0.15), (-0.6, 0.15)]),
    _polygon([(0.0, -0.5), (0.65, 0.0), (0.0, 0.5)]),
)
_FLAME = _union(
    _polygon([(0.0, -0.8), (0.45, -0.05), (-0.45, -0.05)]),
    _circle(0.0, 0.2, 0.5),
)
_PERSON = _union(
    _circle(0.0, -0.48, 0.3),
    _polygon([(0.0, -0.3), (0.62, 0.82), (-0.62, 0.82)]),
)
_RABBIT = _union(
    _ellipse(0.0, 0.4, 0.55, 0.38),
    _circle(0.0, -0.05, 0.3),
    _ellipse(-0.15, -0.52, 0.1, 0.32),
    _ellipse(0.15, -0.52, 0.1, 0.32),
)
_BUSH = _union(
    _circle(-0.45, -0.4, 0.3),
    _circle(0.35, -0.5, 0.28),
    _circle(-0.1, 0.1, 0.33),
    _circle(0.5, 0.35, 0.3),
    _circle(-0.55, 0.55, 0.25),
)

Layers = tuple[str, tuple[tuple[Mask, str], ...]]


def _piece(shape: Mask, fill: str, edge: str, bg: str = _BOARD, scale: float = 0.8) -> Layers:
    """A shape with a coloured outline: the shape in ``edge``, then shrunk in ``fill``."""
    return bg, ((shape, edge), (_scaled(shape, scale, 0.0, 0.1), fill))


def _highlighted(style: Layers) -> Layers:
    bg, layers = style
    return bg, ((_ring(0.0, 0.0, 1.0, 0.8), _HIGHLIGHT), *layers)


def _arrow(quarter_turns: int) -> Layers:
    return "#ffffff", (
        (_ring(0.0, 0.0, 0.98, 0.9), "#b0b0b0"),
        (_rotated(_ARROW_RIGHT, quarter_turns), "#7b2fbf"),
    )


_BLACK_KING = _piece(_CROWN, "#202020", "#000000")
_WHITE_KING = _piece(_CROWN, "#fbfbf5", "#202020", scale=0.78)
_WHITE_QUEEN = _piece(_CORONET, "#fbfbf5", "#202020", scale=0.76)
_BLOCK = ("#2f55b8", ((_square(0.72), "#4f78de"),))

STYLES: dict[str, Layers] = {
    "empty": (_LIGHT, ()),
    "token": (_LIGHT, ((_circle(0, 0, 0.7), "#5a3a12"), (_circle(0, 0, 0.58), "#c8892f"))),
    "black_king": _BLACK_KING,
    "white_king": _WHITE_KING,
    "white_queen": _WHITE_QUEEN,
    "highlighted_white_queen": _highlighted(_WHITE_QUEEN),
    "highlighted_white_king": _highlighted(_WHITE_KING),
    "highlighted_black_king": _highlighted(_BLACK_KING),
    "falling_token": (
        "#dff1ff",
        ((_circle(0, 0, 0.7), "#0e4c8f"), (_circle(0, 0, 0.58), "#2a8be6")),
    ),
    "red_token": ("#ffe2cc", ((_FLAME, "#d8261b"), (_scaled(_FLAME, 0.55, 0.0, 0.25), "#ffa11f"))),
    "static_token": ("#6f6f6f", ((_square(0.78), "#9b9b9b"),)),
    "advance_token": (
        "#2e9e4f",
        ((_polygon([(-0.6, -0.45), (0.6, -0.45), (0.0, 0.6)]), "#ffffff"),),
    ),
    "drawn_token": _BLOCK,
    "drawn": _BLOCK,
    "agent": (_LIGHT, ((_PERSON, "#b65a00"), (_scaled(_PERSON, 0.78, 0.0, 0.05), "#f08a1c"))),
    "star": (_LIGHT, ((_star(0.9, 0.38), "#b8860b"), (_star(0.72, 0.3), "#f8cd1f"))),
    "left_arrow": _arrow(2),
    "right_arrow": _arrow(0),
    "up_arrow": _arrow(3),
    "down_arrow": _arrow(1),
    "target": ("#e4f2d5", ((_RABBIT, "#5e4530"), (_scaled(_RABBIT, 0.85, 0.0, 0.15), "#a8845f"))),
    "wall": ("#2c5e2a", ((_BUSH, "#3f8a3a"),)),
}
"""Token name -> (background colour, layers of (shape, colour) painted in order)."""


# --------------------------------------------------------------------------- sprites
def _draw_sprite(style: Layers, cell: int) -> Image:
    n = cell * _SUPER
    coords = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, y = np.meshgrid(coords, coords)
    bg, layers = style
    img = np.broadcast_to(_rgb(bg), (cell, cell, 3)).copy()
    for mask, colour in layers:
        alpha = mask(x, y).reshape(cell, _SUPER, cell, _SUPER).mean(axis=(1, 3))[..., None]
        img = img * (1.0 - alpha) + _rgb(colour) * alpha
    out = np.rint(img).astype(np.uint8)
    out[0, :] = _GRID_LINE
    out[:, 0] = _GRID_LINE
    return out


@cache
def sprite(token: str, cell: int = CELL) -> Image:
    """The (read-only) ``cell`` x ``cell`` RGB sprite of ``token``, grid lines on top and left."""
    try:
        style = STYLES[token]
    except KeyError:
        raise InvalidSettingsError(
            f"no drawing style for token {token!r}; known: {', '.join(STYLES)}"
        ) from None
    out = _draw_sprite(style, cell)
    out.setflags(write=False)
    return out


@cache
def _sheet(tokens: tuple[str, ...], cell: int) -> Image:
    return np.stack([sprite(t, cell) for t in tokens])


def render_codes(
    tokens: tuple[str, ...], codes: Any, action: Action | None = None, cell: int = CELL
) -> Image:
    """RGB image (``uint8``, (H*cell) x (W*cell) x 3) of a code grid; ``action``'s cell outlined."""
    arr = np.asarray(codes)
    if arr.ndim != 2 or arr.size == 0 or arr.dtype.kind not in "iu":
        raise InvalidSettingsError(
            f"expected a non-empty 2-D integer code grid, got {arr.dtype} {arr.shape}"
        )
    if arr.min() < 0 or arr.max() >= len(tokens):
        raise InvalidSettingsError(f"codes must lie in 0..{len(tokens) - 1} (one per token)")
    h, w = arr.shape
    tiles = _sheet(tuple(tokens), cell)[arr]
    img: Image = tiles.transpose(0, 2, 1, 3, 4).reshape(h * cell, w * cell, 3)
    img[-1, :] = _GRID_LINE
    img[:, -1] = _GRID_LINE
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
class HasTokens(Protocol):
    """What drawing needs of a game: its tokens (every :class:`~twolip.games.base.Game`)."""

    @property
    def tokens(self) -> tuple[str, ...]: ...


def render_rollout(game: HasTokens, rollout: Rollout) -> list[Image]:
    """One frame per state; each frame but the last outlines the click made from it."""
    frames = [
        render_codes(game.tokens, state, action)
        for state, action in zip(rollout.states, rollout.actions, strict=False)
    ]
    if len(rollout.states) > len(rollout.actions):
        frames.append(render_codes(game.tokens, rollout.states[-1]))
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
