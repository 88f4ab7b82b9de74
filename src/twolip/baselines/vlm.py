"""The VLM-Imitation baseline (paper Section 4.2): a vision-language model imitates from images.

The demonstrations are shown as labelled frames (each demonstrated state with the expert's click
outlined, in order, so the next frame shows what the click did), followed by an image of the new
state; the model is asked for the next click as a JSON object ``{"row": r, "col": c}``. No
feature, program or training is involved: this tests whether a multimodal model can imitate
directly from pixels.

Every call goes through :class:`~twolip.llm.client.LLMClient`, so it is cached: the prompt is
a pure function of the demonstrations and the state (PNG encoding is deterministic), hence a state
seen before is answered from the cache and a rerun makes no request. A reply that names no cell,
or a cell off the grid, is a wasted step (``act`` returns None); errors of the client itself
(no key, budget spent, server unreachable) propagate, since they say nothing about the model.
"""

from __future__ import annotations

import base64
import io
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.data import Demonstration
from twolip.errors import InvalidSettingsError, TwolipError
from twolip.games import Action, CodeGrid, Game
from twolip.llm.client import LLMClient
from twolip.llm.config import Usage

__all__ = ["VLMPolicy", "allocate_frames", "encode_png", "parse_click"]

MIN_CELL_PX = 8  # the click outline is 2 px on each side; smaller cells leave no sprite visible
MAX_CELL_PX = 64

SYSTEM_PROMPT = (
    "You imitate an expert playing a grid game. You are shown the expert's demonstrations as "
    "images and must choose the expert's next click in a new state. Answer with only a JSON "
    'object {"row": r, "col": c} and nothing else.'
)

_FENCE = re.compile(r"```[a-zA-Z0-9_-]*+\s*+(.*?)```", re.DOTALL)  # *+: linear on long blanks
_OBJECT = re.compile(r"\{[^{}]*\}")
_PAIR = re.compile(r"[(\[]\s*(-?\d+)\s*,\s*(-?\d+)\s*[)\]]")
_NAMED = re.compile(r"\brow\D{0,12}?(-?\d+)\D{1,20}?\bcol(?:umn)?\D{0,12}?(-?\d+)", re.I)


def encode_png(image: npt.NDArray[np.uint8]) -> str:
    """A ``data:image/png;base64,...`` URL of an RGB image (the form chat APIs accept)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def allocate_frames(lengths: Sequence[int], budget: int) -> list[int]:
    """Frames per demonstration: one per demo per round (first steps first) until ``budget``.

    ``lengths[i]`` is how many frames demo ``i`` has (its clicks plus its final state). Spreading
    round-robin shows the start of every demo before the late steps of any one.
    """
    counts = [0] * len(lengths)
    left = max(0, budget)
    while left > 0:
        progressed = False
        for i, n in enumerate(lengths):
            if left == 0:
                break
            if counts[i] < n:
                counts[i] += 1
                left -= 1
                progressed = True
        if not progressed:
            break
    return counts


def _as_index(value: Any) -> int | None:
    """An integer coordinate from a JSON value (int, integral float or numeric string)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str) and re.fullmatch(r"\s*-?\d+\s*", value):
        return int(value)
    return None


def _from_object(obj: Any) -> Action | None:
    if isinstance(obj, list) and len(obj) == 2:
        r, c = _as_index(obj[0]), _as_index(obj[1])
        return (r, c) if r is not None and c is not None else None
    if not isinstance(obj, dict):
        return None
    keys = {str(k).strip().lower(): v for k, v in obj.items()}
    for key in ("click", "action", "cell", "answer"):
        if key in keys:
            nested = _from_object(keys[key])
            if nested is not None:
                return nested
    row = keys.get("row", keys.get("r"))
    col = keys.get("col", keys.get("column", keys.get("c")))
    r, c = _as_index(row), _as_index(col)
    return (r, c) if r is not None and c is not None else None


def _from_json(text: str) -> Action | None:
    try:
        return _from_object(json.loads(text.strip()))
    except (ValueError, RecursionError):  # RecursionError: JSON nested thousands deep
        return None


def parse_click(text: str) -> Action | None:
    """The click a reply names, or None.

    Tolerant of what models add around the answer: code fences, prose, a ``(r, c)`` pair, or
    ``row r, column c``. The prompt asks for JSON, so a JSON answer (fenced, bare, or the whole
    reply) outranks a pair in prose, which may be commentary ("this avoids the wall at (0, 0)");
    within a form the last answer wins (models reason, then answer).
    """
    found: list[tuple[int, int, Action | None]] = [
        (1, m.end(), _from_json(m.group(1))) for m in _FENCE.finditer(text)
    ]
    found.append((1, len(text), _from_json(text)))  # the whole reply as one JSON value
    found += [(1, m.end(), _from_json(m.group(0))) for m in _OBJECT.finditer(text)]
    found += [
        (0, m.end(), (int(m.group(1)), int(m.group(2))))
        for m in (*_NAMED.finditer(text), *_PAIR.finditer(text))
    ]
    answers = [(rank, end, click) for rank, end, click in found if click is not None]
    return max(answers, key=lambda a: a[:2])[2] if answers else None


@dataclass(frozen=True)
class _Frame:
    demo: int
    step: int
    codes: CodeGrid
    action: Action | None  # None for a demo's final state


class VLMPolicy:
    """Act by asking a vision-language model, shown the demonstrations as images.

    ``max_demo_images`` caps the demonstration frames in every request (spread over the demos,
    first steps first, see :func:`allocate_frames`); ``cell_px`` is the side of a cell in the
    images; ``include_text`` adds each frame's symbol grid (and the legend) next to its image.
    ``seed`` is added to the client's sampling seed, so runs with different seeds are sampled
    (and cached) separately; 0 sends the client's seed unchanged. Construction has no side
    effects: the frames are rendered on the first :meth:`act`.
    """

    def __init__(
        self,
        client: LLMClient,
        game: Game,
        demos: Sequence[Demonstration],
        *,
        max_demo_images: int = 12,
        cell_px: int = 16,
        include_text: bool = False,
        seed: int = 0,
    ) -> None:
        if isinstance(max_demo_images, bool) or not isinstance(max_demo_images, int):
            raise TypeError(f"max_demo_images must be an int, got {max_demo_images!r}")
        if max_demo_images < 0:
            raise InvalidSettingsError(f"max_demo_images must be >= 0, got {max_demo_images}")
        if isinstance(cell_px, bool) or not isinstance(cell_px, int):
            raise TypeError(f"cell_px must be an int, got {cell_px!r}")
        if not MIN_CELL_PX <= cell_px <= MAX_CELL_PX:
            raise InvalidSettingsError(
                f"cell_px must be in {MIN_CELL_PX}..{MAX_CELL_PX}, got {cell_px}"
            )
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise TypeError(f"seed must be an int, got {seed!r}")
        for i, demo in enumerate(demos):
            if len(demo.states) != len(demo.actions):
                raise InvalidSettingsError(
                    f"demonstration {i} has {len(demo.states)} states but "
                    f"{len(demo.actions)} actions; expected one action per state"
                )
        self.client = client
        self.game = game
        self.demos = tuple(demos)
        self.max_demo_images = max_demo_images
        self.cell_px = cell_px
        self.include_text = include_text
        self.seed = seed
        self.unparsed_replies = 0
        """Replies that named no cell (wasted steps)."""
        self.off_grid_replies = 0
        """Replies that named a cell off the grid (wasted steps)."""
        self._demo_parts: list[dict[str, Any]] | None = None
        self._num_demo_images = 0

    # ------------------------------------------------------------------ accounting
    @property
    def usage(self) -> Usage:
        """The client's usage (shared with anything else that uses the same client)."""
        return self.client.usage

    @property
    def requests_made(self) -> int:
        """Requests the client sent to the server (cache hits excluded)."""
        return self.client.usage.requests

    @property
    def num_demo_images(self) -> int:
        """Demonstration images in every request."""
        self._demo_content()
        return self._num_demo_images

    # ------------------------------------------------------------------ prompt
    def _frames(self) -> list[_Frame]:
        """The demonstration frames shown, in demo order then step order."""
        finals: list[CodeGrid | None] = []
        for demo in self.demos:
            final = None
            if demo.actions:
                try:
                    final = self.game.step_codes(demo.states[-1], demo.actions[-1])[0]
                except TwolipError:
                    final = None
            finals.append(final)
        lengths = [
            len(d.actions) + (f is not None) for d, f in zip(self.demos, finals, strict=True)
        ]
        counts = allocate_frames(lengths, self.max_demo_images)
        frames = []
        for i, (demo, final, n) in enumerate(zip(self.demos, finals, counts, strict=True)):
            for t in range(min(n, len(demo.actions))):
                r, c = demo.actions[t]
                frames.append(_Frame(i, t, demo.states[t], (int(r), int(c))))
            if final is not None and n > len(demo.actions):
                frames.append(_Frame(i, len(demo.actions), final, None))
        return frames

    def _grid_text(self, codes: CodeGrid) -> str:
        return "Symbol grid:\n" + self.game.to_text(codes)

    def _image_part(self, codes: CodeGrid, action: Action | None) -> dict[str, Any]:
        image = self.game.render(codes, action, cell=self.cell_px)
        return {"type": "image_url", "image_url": {"url": encode_png(image)}}

    def _demo_content(self) -> list[dict[str, Any]]:
        """The part of every request before the current state: rules, conventions, demos."""
        if self._demo_parts is not None:
            return self._demo_parts
        frames = self._frames()
        intro = [
            f"Game: {self.game.name}.",
            f"Rules: {self.game.rules}",
            "Each image shows the grid as square cells. Cells are numbered (row, col): row 0 is "
            "the top row and rows increase downwards; column 0 is the leftmost column and "
            "columns increase to the right. Demonstrations and steps are numbered from 0.",
            "In a demonstration frame, the cell the expert clicked in that state is outlined in "
            "magenta; the next frame of the same demonstration is the state after that click "
            "(and, in games with an opponent, its reply). A frame labelled 'final' is the state "
            "after the demonstration's last click.",
        ]
        if self.include_text:
            legend = ", ".join(f"{s} = {t}" for s, t in self.game.legend().items())
            intro.append(
                f"Each image is also given as a symbol grid, one character per cell: {legend}."
            )
        if frames:
            intro.append(f"Here are {len(frames)} frames from the expert's demonstrations.")
        else:
            intro.append("No demonstration frames are available.")
        parts: list[dict[str, Any]] = [{"type": "text", "text": "\n".join(intro)}]
        for frame in frames:
            h, w = frame.codes.shape
            if frame.action is None:
                label = f"demo {frame.demo} final state (after step {frame.step - 1}), {h}x{w}:"
            else:
                r, c = frame.action
                label = f"demo {frame.demo} step {frame.step}: clicked ({r}, {c})"
            if self.include_text:
                label += "\n" + self._grid_text(frame.codes)
            parts.append({"type": "text", "text": label})
            parts.append(self._image_part(frame.codes, frame.action))
        self._demo_parts = parts
        self._num_demo_images = len(frames)
        return parts

    def messages(self, codes: CodeGrid) -> list[dict[str, Any]]:
        """The chat request for state ``codes`` (demos first, so servers can reuse the prefix)."""
        h, w = codes.shape
        question = (
            f"New state: {h} rows x {w} columns (rows 0..{h - 1} from top to bottom, columns "
            f"0..{w - 1} from left to right). No cell is outlined."
        )
        content = [*self._demo_content(), {"type": "text", "text": question}]
        content.append(self._image_part(codes, None))
        tail = (
            "Which cell would the expert click in this new state? Answer with ONLY a JSON "
            'object {"row": r, "col": c}, with 0 <= r < ' + f"{h} and 0 <= c < {w}."
        )
        if self.include_text:
            tail = self._grid_text(codes) + "\n" + tail
        content.append({"type": "text", "text": tail})
        return [
            {"role": "system", "content": SYSTEM_PROMPT},
            {"role": "user", "content": content},
        ]

    def _request_seed(self) -> int | None:
        base = self.client.config.seed
        if self.seed == 0:
            return base
        return (base or 0) + self.seed

    # ------------------------------------------------------------------ acting
    def act(self, codes: CodeGrid, rng: np.random.Generator) -> Action | None:
        """The click the model names for ``codes``, or None (a wasted step) if it names none
        on the grid. ``rng`` is unused: sampling is the client's, seeded, and cached."""
        reply = self.client.complete(self.messages(codes), seed=self._request_seed())
        click = parse_click(reply.text)
        if click is None:
            self.unparsed_replies += 1
            return None
        h, w = codes.shape
        r, c = click
        if not (0 <= r < h and 0 <= c < w):
            self.off_grid_replies += 1
            return None
        return r, c

    __call__ = act

    def __repr__(self) -> str:
        return (
            f"VLMPolicy(game={self.game.name!r}, demos={len(self.demos)}, "
            f"max_demo_images={self.max_demo_images}, cell_px={self.cell_px})"
        )
