"""Numpy kernel that evaluates a compiled set of DSL programs at every cell of a state at once.

:class:`twolip.features.dsl.compiler.ProgramEvaluator` compiles programs into a :class:`MaskPlan`: every
distinct local program becomes one *slot*, a Boolean plane over the grid padded by a margin, and
slots are grouped (by dependency level, kind and direction) so that each group is a few whole-stack
numpy operations. This module knows nothing of program syntax.

Exactness. Out-of-bounds cells hold an extra "None" code, so ``cell_is_value`` is exact on the whole
padded plane. A shift or a scan of direction ``d`` is exact on a margin ``|d|`` smaller than its
children (scans only look past the grid one step, at the first out-of-bounds cell, or keep going
through in-bounds cells). The margin is the largest total displacement of any program, so every
slot is exact wherever a parent reads it; whatever lies beyond is never read where it matters.

Layout. Planes are stored row-major and flattened, and a whole group's stack is shifted as one
flat array: a shift by ``(dr, dc)`` is one contiguous slice at offset ``dr * width + dc``. Where
that wraps into the next row or plane, the cell lies outside the exact region above (or, inside a
scan, is only read where the walk has stopped), so wrapped values are never used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twolip.errors import InvalidGridError

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]

SCAN_TIMEOUT = 50
"""Steps after which ``scanning`` gives up and returns False (``max_timeout`` in the original)."""


@dataclass(frozen=True)
class CellGroup:
    """Slots ``start:stop`` are ``cell_is_value(codes[i])`` (code ``n_tokens`` means None)."""

    start: int
    stop: int
    codes: npt.NDArray[np.int16]


@dataclass(frozen=True)
class ShiftGroup:
    """Slots ``start:stop`` are ``shifted(direction, children[i])``."""

    start: int
    stop: int
    direction: tuple[int, int]
    children: IntArray


@dataclass(frozen=True)
class ScanGroup:
    """Slots ``start:stop`` are ``scanning(direction, true_children[i], false_children[i])``."""

    start: int
    stop: int
    direction: tuple[int, int]
    true_children: IntArray
    false_children: IntArray


@dataclass(frozen=True)
class CountGroup:
    """Slots ``start:stop`` are ``around(codes[i], counts[i])``: exactly that many of the eight
    neighbours hold the code (``beside``: of the four that share a side); exact one cell inside
    the plane's edge, like a shift by one."""

    start: int
    stop: int
    codes: npt.NDArray[np.int16]
    counts: npt.NDArray[np.int16]
    beside: bool = False


@dataclass(frozen=True)
class NearestGroup:
    """Slots ``start:stop`` are ``nearest(codes[i], anchors[i])``: the cells holding the code
    at the least Manhattan distance from the first cell holding the anchor (none without it)."""

    start: int
    stop: int
    codes: npt.NDArray[np.int16]
    anchors: npt.NDArray[np.int16]


@dataclass(frozen=True)
class ParityGroup:
    """Slots ``start:stop`` are ``even_count(codes[i])``, the same at every cell."""

    start: int
    stop: int
    codes: npt.NDArray[np.int16]


@dataclass(frozen=True)
class LineGroup:
    """Slots ``start:stop`` are ``along(direction, codes[i], counts[i])``: exactly that many
    cells further along the direction hold the code (``counts[i]`` -1: an even number). Exact
    on the whole padded plane, since no cell beyond it holds a token."""

    start: int
    stop: int
    direction: tuple[int, int]
    codes: npt.NDArray[np.int16]
    counts: npt.NDArray[np.int16]


Group = CellGroup | ShiftGroup | ScanGroup | CountGroup | NearestGroup | ParityGroup | LineGroup


@dataclass(frozen=True)
class MaskPlan:
    """Everything needed to turn a code grid into ``(n_programs, H, W)`` masks.

    Groups are in dependency order. ``action_*`` describe ``at_action_cell`` programs (their mask
    is the slot's plane), ``cell_*`` describe ``at_cell_with_value`` programs (one scalar per state:
    the slot at the first cell holding the value, or the slot's value at None when there is none).
    """

    n_tokens: int
    n_programs: int
    n_slots: int
    margin: tuple[int, int]
    groups: tuple[Group, ...]
    action_programs: IntArray
    action_slots: IntArray
    cell_programs: IntArray
    cell_codes: IntArray
    cell_slots: IntArray
    none_values: BoolArray
    """Per slot: the local program's value when its cell is None (grid-independent)."""

    def masks(self, codes: npt.NDArray[np.integer]) -> BoolArray:
        """Boolean ``(n_programs, H, W)``: each program's value for the click at every cell."""
        codes = _check_codes(codes, self.n_tokens)
        h, w = codes.shape
        mr, mc = self.margin
        hp, wp = h + 2 * mr, w + 2 * mc
        padded = np.full((hp, wp), self.n_tokens, dtype=np.int16)
        padded[mr : mr + h, mc : mc + w] = codes
        inside = np.zeros((hp, wp), dtype=bool)
        inside[mr : mr + h, mc : mc + w] = True

        # Planes are flattened row-major, so a shift by (dr, dc) is one contiguous slice at offset
        # dr*wp + dc. It wraps across rows only at cells whose values are never used (see module).
        vals = np.zeros((self.n_slots, hp * wp), dtype=bool)
        for g in self.groups:
            if isinstance(g, CellGroup):
                vals[g.start : g.stop] = padded.reshape(1, -1) == g.codes[:, None]
            elif isinstance(g, CountGroup):
                around = _neighbour_counts(padded[None] == g.codes[:, None, None], g.beside)
                vals[g.start : g.stop] = (around == g.counts[:, None, None]).reshape(
                    len(around), -1
                )
            elif isinstance(g, NearestGroup):
                vals[g.start : g.stop] = _nearest(padded, inside, codes, g, (mr, mc))
            elif isinstance(g, ParityGroup):
                counts = (codes.reshape(1, -1) == g.codes[:, None]).sum(axis=1)
                vals[g.start : g.stop] = (counts % 2 == 0)[:, None]
            elif isinstance(g, LineGroup):
                beyond = _counts_along(padded[None] == g.codes[:, None, None], g.direction)
                even = g.counts[:, None, None] < 0
                hits = np.where(even, beyond % 2 == 0, beyond == g.counts[:, None, None])
                vals[g.start : g.stop] = hits.reshape(len(hits), -1)
            elif isinstance(g, ShiftGroup):
                offset = g.direction[0] * wp + g.direction[1]
                _shift_into(vals[g.start : g.stop], vals, g.children, offset)
            else:
                steps = _scan_steps(g.direction, h, w)
                offset = g.direction[0] * wp + g.direction[1]
                t, f = vals[g.true_children], vals[g.false_children]
                _scan_into(vals[g.start : g.stop], t, f, inside.reshape(1, -1), offset, steps)

        planes = vals.reshape(self.n_slots, hp, wp)
        out = np.empty((self.n_programs, h, w), dtype=bool)
        if len(self.action_programs):
            out[self.action_programs] = planes[self.action_slots, mr : mr + h, mc : mc + w]
        if len(self.cell_programs):
            eq = codes.reshape(1, -1) == np.arange(self.n_tokens + 1)[:, None]
            present = eq.any(axis=1)  # the None code (last) never matches a cell
            rows, cols = np.divmod(eq.argmax(axis=1)[self.cell_codes], w)
            at_cell = planes[self.cell_slots, rows + mr, cols + mc]
            scal = np.where(present[self.cell_codes], at_cell, self.none_values[self.cell_slots])
            out[self.cell_programs] = scal[:, None, None]
        return out


def _neighbour_counts(eq: BoolArray, beside: bool = False) -> npt.NDArray[np.int16]:
    """How many of each cell's eight neighbours (``beside``: four side neighbours) are set, per
    plane of ``eq`` (m, h, w); the outermost ring counts only the neighbours inside the plane."""
    m, h, w = eq.shape
    ring = np.zeros((m, h + 2, w + 2), dtype=np.int16)
    ring[:, 1:-1, 1:-1] = eq
    total = np.zeros((m, h, w), dtype=np.int16)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            if (dr != 1 or dc != 1) and not (beside and dr != 1 and dc != 1):
                total += ring[:, dr : dr + h, dc : dc + w]
    return total


def _counts_along(eq: BoolArray, direction: tuple[int, int]) -> npt.NDArray[np.int16]:
    """Per plane of ``eq`` (m, h, w) and cell ``x``: how many of ``x + k * direction`` (k >= 1)
    are set, by doubling: the first ``2n`` cells are the first ``n`` from ``x`` and from
    ``x + n * direction``."""
    m, h, w = eq.shape
    total = np.zeros((m, h, w), dtype=np.int16)
    _add_shifted(total, eq, direction)  # the first cell along
    span = 1
    while span * max(abs(direction[0]), abs(direction[1])) < max(h, w):
        far = (direction[0] * span, direction[1] * span)
        _add_shifted(total, total.copy(), far)
        span *= 2
    return total


def _add_shifted(
    dst: npt.NDArray[np.int16], src: npt.NDArray[np.int16] | BoolArray, by: tuple[int, int]
) -> None:
    """``dst[:, r, c] += src[:, r + dr, c + dc]`` where that cell exists (nothing beyond)."""
    dr, dc = by
    h, w = dst.shape[1:]
    if abs(dr) >= h or abs(dc) >= w:
        return
    rows_to, rows_from = slice(max(0, -dr), h - max(0, dr)), slice(max(0, dr), h - max(0, -dr))
    cols_to, cols_from = slice(max(0, -dc), w - max(0, dc)), slice(max(0, dc), w - max(0, -dc))
    dst[:, rows_to, cols_to] += src[:, rows_from, cols_from]


def _nearest(
    padded: npt.NDArray[np.int16],
    inside: BoolArray,
    codes: npt.NDArray[np.integer],
    group: NearestGroup,
    margin: tuple[int, int],
) -> BoolArray:
    hp, wp = padded.shape
    rows, cols = np.divmod(np.arange(hp * wp), wp)
    out = np.zeros((group.stop - group.start, hp * wp), dtype=bool)
    flat = padded.reshape(-1)
    for k, (code, anchor) in enumerate(zip(group.codes, group.anchors, strict=True)):
        at = np.flatnonzero(codes.reshape(-1) == anchor)
        held = (flat == code) & inside.reshape(-1)
        if not len(at) or not held.any():
            continue
        ar, ac = divmod(int(at[0]), codes.shape[1])
        dist = np.abs(rows - (ar + margin[0])) + np.abs(cols - (ac + margin[1]))
        out[k] = held & (dist == dist[held].min())
    return out


def _check_codes(codes: npt.NDArray[np.integer], n_tokens: int) -> npt.NDArray[np.integer]:
    arr = np.asarray(codes)
    if arr.ndim != 2 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise InvalidGridError(
            f"expected a non-empty 2-D integer code grid, got {arr.dtype} array of shape {arr.shape}"
        )
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi >= n_tokens:
        raise InvalidGridError(
            f"code grid holds codes {lo}..{hi}, but the token set has codes 0..{n_tokens - 1}"
        )
    return arr


def _scan_steps(direction: tuple[int, int], h: int, w: int) -> int:
    """How many scan steps to simulate so that the result equals the 50-step original.

    Starting anywhere, a scan passes at most ``run`` in-bounds cells in a row before it reaches
    an out-of-bounds cell, where it always stops; so ``run + 1`` steps settle every cell and any
    larger count gives the same answer. A power of two is cheapest for the doubling in `_scan_into`.
    """
    dr, dc = direction
    run = min(-(-h // abs(dr)) if dr else h * w, -(-w // abs(dc)) if dc else h * w)
    if run + 1 > SCAN_TIMEOUT:
        return SCAN_TIMEOUT
    return 1 << run.bit_length()


def _windows(size: int, offset: int) -> tuple[slice, slice] | None:
    """(destination, source) windows for ``y[i] = x[i + offset]``; None if nothing overlaps."""
    if abs(offset) >= size:
        return None
    return slice(max(0, -offset), size - max(0, offset)), slice(
        max(0, offset), size - max(0, -offset)
    )


def _shift_into(dst: BoolArray, src: BoolArray, rows: IntArray | None, offset: int) -> None:
    """``dst`` (already False) = ``src[rows]`` (or all of ``src``) shifted by ``offset``, flat."""
    flat = (src if rows is None else src[rows]).reshape(-1)
    win = _windows(flat.size, offset)
    if win is not None:
        dst.reshape(-1)[win[0]] = flat[win[1]]


def _scan_into(
    dst: BoolArray,
    true_vals: BoolArray,
    false_vals: BoolArray,
    inside: BoolArray,
    offset: int,
    steps: int,
) -> None:
    """``dst`` (already False) = ``scanning`` over whole planes, by doubling the number of steps.

    Let ``hit_k(n)`` / ``go_k(n)`` say that a walk visiting ``n, n+d, ...`` stops on a true
    condition within ``k`` cells / has not stopped after ``k`` cells (so it stands on the in-bounds
    cell ``n + k*d``). Then ``hit_{a+b}(n) = hit_a(n) | go_a(n) & hit_b(n + a*d)`` and likewise
    for ``go``, so powers of two compose to ``steps`` in about log2(steps) rounds. The scan from
    ``c`` is ``hit_steps(c + d)``. ``go`` is exact on the whole plane (it implies in-bounds
    cells), so the lookups at ``n + a*d`` that matter never leave the plane's grid.
    """
    go = (inside & ~(true_vals | false_vals)).reshape(-1)
    hit = true_vals.reshape(-1)  # a fresh gather: ours to modify in place
    acc_go: BoolArray | None = None
    acc_hit: BoolArray | None = None
    acc_len = 0
    power = 1
    remaining = steps
    while True:
        rest = remaining >> 1
        if remaining & 1:
            if acc_hit is None or acc_go is None:
                acc_go, acc_hit, acc_len = go, (hit.copy() if rest else hit), power
            else:
                acc_go = _extend(acc_go, acc_hit, go, hit, acc_len * offset, bool(rest))
                acc_len += power
        if not rest:
            break
        go = _extend(go, hit, go, hit, power * offset, True)
        power *= 2
        remaining = rest
    assert acc_hit is not None
    _shift_into(dst, acc_hit, None, offset)


def _extend(
    go: BoolArray, hit: BoolArray, go_b: BoolArray, hit_b: BoolArray, offset: int, need_go: bool
) -> BoolArray:
    """Append a walk (``go_b``, ``hit_b``) at ``offset``: ``hit`` in place; returns the new go."""
    new_go = np.zeros_like(go)
    win = _windows(go.size, offset)
    if win is None:
        return new_go
    to, frm = win
    more = go[to] & hit_b[frm]
    if need_go:
        np.logical_and(go[to], go_b[frm], out=new_go[to])
    hit[to] |= more
    return new_go
