"""Symmetries a game declares: turns and reflections of the board that leave its rule unchanged.

A :class:`Symmetry` is one of the seven non-identity turns and reflections of a rectangle, plus
how tokens rename under it (under a left-right mirror a ``left_arrow`` becomes a
``right_arrow``; under a quarter turn an up-arrow becomes a left-arrow). A game declares the
ones its expert respects (:attr:`twolip.games.Game.symmetries`): the expert, shown the moved
board, clicks the moved cell of its own click, or a cell with the same outcome. Then a
demonstration seen through a symmetry is another demonstration of the same policy, and
:func:`twolip.games.check_game` tests the declaration on the expert's own rollouts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, cast

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidSettingsError
from twolip.games.grids import Action, CodeGrid

Transform = Literal[
    "flip_lr", "flip_ud", "rot90", "rot180", "rot270", "transpose", "anti_transpose"
]
TRANSFORMS: tuple[str, ...] = (
    "flip_lr",
    "flip_ud",
    "rot90",
    "rot180",
    "rot270",
    "transpose",
    "anti_transpose",
)
"""``flip_lr`` swaps left and right, ``flip_ud`` top and bottom; ``rot90`` turns the board a
quarter turn counter-clockwise (what was on the right is now on top), ``rot270`` clockwise;
``transpose`` mirrors it in the main diagonal (row r, column c goes to row c, column r),
``anti_transpose`` in the other one."""

_DESCRIPTIONS = {
    "flip_lr": "the left-right mirror",
    "flip_ud": "the top-bottom mirror",
    "rot90": "the quarter turn counter-clockwise",
    "rot180": "the half turn",
    "rot270": "the quarter turn clockwise",
    "transpose": "the mirror in the main diagonal",
    "anti_transpose": "the mirror in the anti-diagonal",
}


@dataclass(frozen=True)
class Symmetry:
    """A turn or reflection of the board (one of :data:`TRANSFORMS`) and the token renaming
    that goes with it: ``Symmetry("flip_lr", {"left_arrow": "right_arrow", "right_arrow":
    "left_arrow"})``. Tokens not named in ``rename`` keep their name."""

    transform: Transform
    rename: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.transform not in TRANSFORMS:
            raise InvalidSettingsError(
                f"unknown symmetry {self.transform!r}; expected one of {', '.join(TRANSFORMS)}"
            )
        if not isinstance(self.rename, Mapping) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in self.rename.items()
        ):
            raise InvalidSettingsError(
                f"symmetry {self.transform}: rename must map token names to token names, got "
                f"{self.rename!r:.100}"
            )
        object.__setattr__(self, "rename", dict(self.rename))

    def __hash__(self) -> int:
        return hash((self.transform, tuple(sorted(self.rename.items()))))

    def __str__(self) -> str:
        return _DESCRIPTIONS[self.transform]

    def problems(self, tokens: Sequence[str]) -> list[str]:
        """What makes this declaration unusable for a game of ``tokens`` (empty when none)."""
        known = set(tokens)
        out = [
            f"{self.transform} renames {name!r}, which is not a token"
            for name in (*self.rename, *self.rename.values())
            if name not in known
        ]
        if not out:
            image = [self.rename.get(t, t) for t in tokens]
            if len(set(image)) != len(image):
                twice = sorted({t for t in image if image.count(t) > 1})
                out.append(
                    f"{self.transform} renames two tokens to {twice[0]!r}; a renaming must be "
                    "one-to-one (name both directions, e.g. left -> right and right -> left)"
                )
        return out

    def code_map(self, tokens: Sequence[str]) -> npt.NDArray[np.int64]:
        """Each token's code after the renaming (a permutation of ``range(len(tokens))``)."""
        index = {t: i for i, t in enumerate(tokens)}
        return np.array([index[self.rename.get(t, t)] for t in tokens], dtype=np.int64)

    def grid(self, codes: CodeGrid, code_map: npt.NDArray[np.int64]) -> CodeGrid:
        """The board moved and its tokens renamed (``code_map`` from :meth:`code_map`)."""
        moved = _move(codes, self.transform)
        out: CodeGrid = code_map[moved].astype(codes.dtype)
        return out

    def cell(self, cell: Action, shape: tuple[int, ...]) -> Action:
        """Where cell ``(row, col)`` of a board of ``shape`` lands on the moved board."""
        r, c = cell
        h, w = shape[0], shape[1]
        t = self.transform
        if t == "flip_lr":
            return r, w - 1 - c
        if t == "flip_ud":
            return h - 1 - r, c
        if t == "rot90":
            return w - 1 - c, r
        if t == "rot180":
            return h - 1 - r, w - 1 - c
        if t == "rot270":
            return c, h - 1 - r
        if t == "transpose":
            return c, r
        return w - 1 - c, h - 1 - r


def _move(codes: CodeGrid, transform: str) -> CodeGrid:
    if transform == "flip_lr":
        return codes[:, ::-1]
    if transform == "flip_ud":
        return codes[::-1, :]
    if transform == "rot90":
        return np.rot90(codes, 1)
    if transform == "rot180":
        return codes[::-1, ::-1]
    if transform == "rot270":
        return np.rot90(codes, 3)
    if transform == "transpose":
        return codes.T
    return codes[::-1, ::-1].T


def mirror_lr(rename: Mapping[str, str] | None = None) -> Symmetry:
    """The left-right mirror, with tokens named in ``rename`` swapped both ways
    (``mirror_lr({"left_arrow": "right_arrow"})`` also maps right to left)."""
    pairs = dict(rename or {})
    both = {**{v: k for k, v in pairs.items()}, **pairs}
    return Symmetry("flip_lr", both)


DIRECTIONS: dict[str, tuple[int, int]] = {
    "up": (-1, 0),
    "down": (1, 0),
    "left": (0, -1),
    "right": (0, 1),
    "up_left": (-1, -1),
    "up_right": (-1, 1),
    "down_left": (1, -1),
    "down_right": (1, 1),
}
"""The directions a token may point in (:func:`square_symmetries`), as (row, column) steps."""


def square_symmetries(
    pointing: Mapping[str, str] | None = None, transforms: Sequence[str] = TRANSFORMS
) -> tuple[Symmetry, ...]:
    """The turns and mirrors of the square (``transforms``, default all seven), each renaming
    the tokens that point somewhere: ``pointing`` maps such a token to its direction, one of
    :data:`DIRECTIONS` (``{"up_arrow": "up", "down_arrow": "down", "left_arrow": "left",
    "right_arrow": "right"}``), and under a transform a token becomes the token that points
    where it points once moved (under ``rot90`` a right arrow becomes the up arrow). Every
    direction a transform reaches must have its token."""
    named = dict(pointing or {})
    for token, direction in named.items():
        if direction not in DIRECTIONS:
            raise InvalidSettingsError(
                f"token {token!r} points {direction!r}; expected one of {', '.join(DIRECTIONS)}"
            )
    by_step = {DIRECTIONS[d]: t for t, d in named.items()}
    if len(by_step) != len(named):
        raise InvalidSettingsError(f"two tokens point the same way in {named!r}")
    out = []
    for transform in transforms:
        if transform not in MATRICES:
            raise InvalidSettingsError(
                f"unknown symmetry {transform!r}; expected one of {', '.join(TRANSFORMS)}"
            )
        a, b, c, d = MATRICES[transform]
        rename = {}
        for token, direction in named.items():
            dr, dc = DIRECTIONS[direction]
            step = (a * dr + b * dc, c * dr + d * dc)
            if step not in by_step:
                raise InvalidSettingsError(
                    f"under {transform} the token {token!r} points {_name_of(step)}, and no "
                    "token points that way: name it in pointing, or leave out that transform"
                )
            if by_step[step] != token:
                rename[token] = by_step[step]
        out.append(Symmetry(cast(Transform, transform), rename))
    return tuple(out)


def _name_of(step: tuple[int, int]) -> str:
    return next(name for name, s in DIRECTIONS.items() if s == step)


MATRICES: dict[str, tuple[int, int, int, int]] = {
    "flip_lr": (1, 0, 0, -1),
    "flip_ud": (-1, 0, 0, 1),
    "rot90": (0, -1, 1, 0),
    "rot180": (-1, 0, 0, -1),
    "rot270": (0, 1, -1, 0),
    "transpose": (0, 1, 1, 0),
    "anti_transpose": (0, -1, -1, 0),
}
"""How each transform moves a step ``(dr, dc)``: to ``(a*dr + b*dc, c*dr + d*dc)`` for the
matrix ``(a, b, c, d)`` (``rot90``: a step right becomes a step up)."""

IDENTITY = (1, 0, 0, 1)

GroupElement = tuple[tuple[int, int, int, int], tuple[tuple[str, str], ...]]
"""A step matrix and the tokens it renames, as ``(token, image)`` pairs of changed tokens only:
one element of a game's symmetry group, in the plain form the program grammar reads."""


def _compose(a: GroupElement, b: GroupElement, tokens: Sequence[str]) -> GroupElement:
    """``a`` after ``b``: steps through ``b``'s matrix then ``a``'s, tokens likewise."""
    (a0, a1, a2, a3), ra = a
    (b0, b1, b2, b3), rb = b
    matrix = (a0 * b0 + a1 * b2, a0 * b1 + a1 * b3, a2 * b0 + a3 * b2, a2 * b1 + a3 * b3)
    first, then = dict(rb), dict(ra)
    rename = []
    for t in tokens:
        image = first.get(t, t)
        image = then.get(image, image)
        if image != t:
            rename.append((t, image))
    return matrix, tuple(rename)


def element_symmetry(element: GroupElement) -> Symmetry | None:
    """The :class:`Symmetry` one group element is (None for the identity)."""
    matrix, rename = element
    if matrix == IDENTITY:
        return None
    transform = next(t for t, m in MATRICES.items() if m == matrix)
    return Symmetry(transform, dict(rename))  # type: ignore[arg-type]


def symmetry_group(
    symmetries: Sequence[Symmetry], tokens: Sequence[str]
) -> tuple[GroupElement, ...]:
    """The group the declared ``symmetries`` generate (every composition of them), the identity
    first, then in the order compositions are found; each element once."""
    identity: GroupElement = (IDENTITY, ())
    generators = [(MATRICES[s.transform], tuple(sorted(s.rename.items()))) for s in symmetries]
    generators = [(m, tuple((k, v) for k, v in r if k != v)) for m, r in generators]
    group = [identity]
    frontier = [identity]
    while frontier:
        grown = []
        for element in frontier:
            for g in generators:
                product = _compose(g, element, tokens)
                if product not in group:
                    group.append(product)
                    grown.append(product)
        frontier = grown
    return tuple(group)
