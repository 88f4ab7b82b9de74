"""What a token looks like: sprites drawn with numpy (no image assets), and the shapes they use.

A :class:`Sprite` is a background colour and layers of (shape, colour) painted in order; a shape
is a predicate on point coordinates (x right, y down, the cell spans [-1, 1]), anti-aliased by
supersampling. Each game names the sprite of each of its tokens (:attr:`twolip.games.Game.styles`);
a token it leaves out gets a distinct coloured shape from :func:`default_sprites`.
``Sprite.of("circle", "#d8261b")`` makes a simple one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError

Image = npt.NDArray[np.uint8]
Mask = Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.bool_]]

CELL = 24
"""Side of one cell in pixels."""
_SUPER = 4
GRID_LINE = (150, 150, 150)
_HIGHLIGHT = "#ffd21f"
BOARD = "#e9dcc0"
LIGHT = "#f4f1e8"


def _rgb(hex_colour: str) -> npt.NDArray[np.float64]:
    h = hex_colour.lstrip("#")
    return np.array([int(h[i : i + 2], 16) for i in (0, 2, 4)], dtype=np.float64)


# --------------------------------------------------------------------------- shapes
# A shape is a predicate on point coordinates (x right, y down, the cell spans [-1, 1]).
def circle(cx: float, cy: float, r: float) -> Mask:
    return lambda x, y: (x - cx) ** 2 + (y - cy) ** 2 <= r * r


def ellipse(cx: float, cy: float, rx: float, ry: float) -> Mask:
    return lambda x, y: ((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2 <= 1.0


def ring(cx: float, cy: float, r_out: float, r_in: float) -> Mask:
    return lambda x, y: (
        (r_in * r_in < (x - cx) ** 2 + (y - cy) ** 2)
        & ((x - cx) ** 2 + (y - cy) ** 2 <= r_out * r_out)
    )


def square(r: float) -> Mask:
    return lambda x, y: np.maximum(np.abs(x), np.abs(y)) <= r


def diamond(r: float) -> Mask:
    return lambda x, y: np.abs(x) + np.abs(y) <= r


def polygon(points: Sequence[tuple[float, float]]) -> Mask:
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


def union(*masks: Mask) -> Mask:
    def inside(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        out = np.zeros(x.shape, dtype=bool)
        for m in masks:
            out |= m(x, y)
        return out

    return inside


def scaled(mask: Mask, s: float, cx: float = 0.0, cy: float = 0.0) -> Mask:
    """``mask`` shrunk (s < 1) or grown about (cx, cy), for outlines."""
    return lambda x, y: mask(cx + (x - cx) / s, cy + (y - cy) / s)


def rotated(mask: Mask, quarter_turns: int) -> Mask:
    """``mask`` turned clockwise on screen; exact on the pixel grid (which is symmetric)."""
    if quarter_turns % 4 == 0:
        return mask
    return rotated(lambda x, y: mask(y, -x), quarter_turns - 1)


def star(r_out: float, r_in: float, cy: float = 0.05) -> Mask:
    angles = -np.pi / 2 + np.arange(10) * np.pi / 5
    radii = np.where(np.arange(10) % 2 == 0, r_out, r_in)
    return polygon(
        [
            (float(r * np.cos(a)), float(cy + r * np.sin(a)))
            for a, r in zip(angles, radii, strict=True)
        ]
    )


_CROWN = polygon(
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
_CORONET = union(
    polygon(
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
    circle(-0.7, -0.33, 0.13),
    circle(0.0, -0.45, 0.13),
    circle(0.7, -0.33, 0.13),
)
_ARROW_RIGHT = union(
    polygon([(-0.6, -0.15), (0.05, -0.15), (0.05, 0.15), (-0.6, 0.15)]),
    polygon([(0.0, -0.5), (0.65, 0.0), (0.0, 0.5)]),
)
_FLAME = union(
    polygon([(0.0, -0.8), (0.45, -0.05), (-0.45, -0.05)]),
    circle(0.0, 0.2, 0.5),
)
_PERSON = union(
    circle(0.0, -0.48, 0.3),
    polygon([(0.0, -0.3), (0.62, 0.82), (-0.62, 0.82)]),
)
_RABBIT = union(
    ellipse(0.0, 0.4, 0.55, 0.38),
    circle(0.0, -0.05, 0.3),
    ellipse(-0.15, -0.52, 0.1, 0.32),
    ellipse(0.15, -0.52, 0.1, 0.32),
)
_BUSH = union(
    circle(-0.45, -0.4, 0.3),
    circle(0.35, -0.5, 0.28),
    circle(-0.1, 0.1, 0.33),
    circle(0.5, 0.35, 0.3),
    circle(-0.55, 0.55, 0.25),
)


# --------------------------------------------------------------------------- sprites
@dataclass(frozen=True)
class Sprite:
    """A cell's picture: a background colour and layers of (shape, colour) painted in order."""

    background: str
    layers: tuple[tuple[Mask, str], ...] = ()

    @classmethod
    def of(
        cls, shape: str, colour: str, background: str = LIGHT, edge: str | None = None
    ) -> Sprite:
        """A sprite of one named shape (:data:`SHAPES`) in ``colour`` on ``background``, outlined
        in ``edge`` when given: ``Sprite.of("circle", "#ffd21f", edge="#7a5b00")``."""
        try:
            mask = SHAPES[shape]
        except KeyError:
            raise InvalidSettingsError(
                f"unknown sprite shape {shape!r}; expected one of {', '.join(SHAPES)}"
            ) from None
        for what, value in (("colour", colour), ("background", background), ("edge", edge)):
            if value is not None and not _is_colour(value):
                raise InvalidSettingsError(
                    f"sprite {what} must be a colour '#rrggbb', got {value!r}"
                )
        if edge is None:
            return cls(background, ((mask, colour),))
        return cls(background, ((mask, edge), (scaled(mask, 0.8, 0.0, 0.0), colour)))

    def image(self, cell: int = CELL) -> Image:
        """The (read-only) ``cell`` x ``cell`` RGB picture, grid lines on top and left."""
        return draw_sprite(self, cell)


def _is_colour(value: object) -> bool:
    if not isinstance(value, str) or len(value) != 7 or value[0] != "#":
        return False
    try:
        int(value[1:], 16)
    except ValueError:
        return False
    return True


def piece(shape: Mask, fill: str, edge: str, bg: str = BOARD, scale: float = 0.8) -> Sprite:
    """A shape with a coloured outline: the shape in ``edge``, then shrunk in ``fill``."""
    return Sprite(bg, ((shape, edge), (scaled(shape, scale, 0.0, 0.1), fill)))


def highlighted(sprite: Sprite) -> Sprite:
    """``sprite`` inside a yellow ring (a selected piece)."""
    return Sprite(sprite.background, ((ring(0.0, 0.0, 1.0, 0.8), _HIGHLIGHT), *sprite.layers))


def arrow(quarter_turns: int) -> Sprite:
    """A purple arrow pointing right, turned clockwise by ``quarter_turns``."""
    return Sprite(
        "#ffffff",
        ((ring(0.0, 0.0, 0.98, 0.9), "#b0b0b0"), (rotated(_ARROW_RIGHT, quarter_turns), "#7b2fbf")),
    )


EMPTY = Sprite(LIGHT)
COIN = Sprite(LIGHT, ((circle(0, 0, 0.7), "#5a3a12"), (circle(0, 0, 0.58), "#c8892f")))
BLACK_KING = piece(_CROWN, "#202020", "#000000")
WHITE_KING = piece(_CROWN, "#fbfbf5", "#202020", scale=0.78)
WHITE_QUEEN = piece(_CORONET, "#fbfbf5", "#202020", scale=0.76)
BALL = Sprite("#dff1ff", ((circle(0, 0, 0.7), "#0e4c8f"), (circle(0, 0, 0.58), "#2a8be6")))
FIRE = Sprite("#ffe2cc", ((_FLAME, "#d8261b"), (scaled(_FLAME, 0.55, 0.0, 0.25), "#ffa11f")))
STONE = Sprite("#6f6f6f", ((square(0.78), "#9b9b9b"),))
GO = Sprite("#2e9e4f", ((polygon([(-0.6, -0.45), (0.6, -0.45), (0.0, 0.6)]), "#ffffff"),))
BLOCK = Sprite("#2f55b8", ((square(0.72), "#4f78de"),))
PERSON = Sprite(LIGHT, ((_PERSON, "#b65a00"), (scaled(_PERSON, 0.78, 0.0, 0.05), "#f08a1c")))
STAR = Sprite(LIGHT, ((star(0.9, 0.38), "#b8860b"), (star(0.72, 0.3), "#f8cd1f")))
ARROW_LEFT, ARROW_RIGHT, ARROW_UP, ARROW_DOWN = arrow(2), arrow(0), arrow(3), arrow(1)
RABBIT = Sprite("#e4f2d5", ((_RABBIT, "#5e4530"), (scaled(_RABBIT, 0.85, 0.0, 0.15), "#a8845f")))
BUSH = Sprite("#2c5e2a", ((_BUSH, "#3f8a3a"),))

SHAPES: dict[str, Mask] = {
    "circle": circle(0.0, 0.0, 0.7),
    "square": square(0.7),
    "diamond": diamond(0.85),
    "triangle": polygon([(0.0, -0.75), (0.72, 0.6), (-0.72, 0.6)]),
    "ring": ring(0.0, 0.0, 0.75, 0.45),
    "star": star(0.85, 0.36),
    "cross": union(
        polygon([(-0.75, -0.2), (0.75, -0.2), (0.75, 0.2), (-0.75, 0.2)]),
        polygon([(-0.2, -0.75), (0.2, -0.75), (0.2, 0.75), (-0.2, 0.75)]),
    ),
    "arrow_right": _ARROW_RIGHT,
    "arrow_down": rotated(_ARROW_RIGHT, 1),
    "arrow_left": rotated(_ARROW_RIGHT, 2),
    "arrow_up": rotated(_ARROW_RIGHT, 3),
    "person": _PERSON,
    "crown": _CROWN,
    "flame": _FLAME,
}
"""The shapes :meth:`Sprite.of` draws by name."""

_PALETTE = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#7f7f7f",
    "#bcbd22",
)
_DEFAULT_SHAPES = ("circle", "square", "diamond", "triangle", "ring", "star", "cross")


def default_sprites(count: int) -> tuple[Sprite, ...]:
    """Sprites for ``count`` tokens no game style names: code 0 (the background) a plain light
    cell, every other code its own pair of shape and colour."""
    out = [EMPTY]
    for i in range(1, count):
        shape = _DEFAULT_SHAPES[(i - 1) % len(_DEFAULT_SHAPES)]
        colour = _PALETTE[(i - 1) % len(_PALETTE)]
        out.append(Sprite.of(shape, colour))
    return tuple(out[:count])


def _draw(sprite: Sprite, cell: int) -> Image:
    n = cell * _SUPER
    coords = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, y = np.meshgrid(coords, coords)
    img = np.broadcast_to(_rgb(sprite.background), (cell, cell, 3)).copy()
    for mask, colour in sprite.layers:
        alpha = mask(x, y).reshape(cell, _SUPER, cell, _SUPER).mean(axis=(1, 3))[..., None]
        img = img * (1.0 - alpha) + _rgb(colour) * alpha
    out = np.rint(img).astype(np.uint8)
    out[0, :] = GRID_LINE
    out[:, 0] = GRID_LINE
    return out


@cache
def draw_sprite(sprite: Sprite, cell: int = CELL) -> Image:
    """The (read-only) ``cell`` x ``cell`` RGB picture of ``sprite``, grid lines on top and left."""
    out = _draw(sprite, cell)
    out.setflags(write=False)
    return out
