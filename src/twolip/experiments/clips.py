"""The report's animations: the demonstrations and a few held-out episodes as looping GIFs,
inline as data URIs, with captions (the template ``templates/report.html.j2`` lays them out)."""

from __future__ import annotations

import base64
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from twolip.evaluation import EvaluationReport
from twolip.games import Game, Rollout
from twolip.games.render import save_gif
from twolip.games.sprites import Image

MAX_STEPS = 60
"""Steps animated per episode; longer episodes show their first ``MAX_STEPS`` clicks."""
FPS = 4.0
MAX_IMAGE_SIDE = 320
"""Longest side of an animation in pixels; the cell size shrinks to fit (down to ``MIN_CELL``)."""
MIN_CELL = 8
MAX_CELL = 20
HOLD_FRAMES = 3
"""Extra copies of the last frame, so the loop pauses on the outcome (Pillow merges them)."""


@dataclass
class Clip:
    """One animated episode, ready to embed."""

    label: str
    caption: str
    gif: bytes
    outcome: str
    """``success``, ``failure`` or ``demo`` (the CSS class of its frame)."""

    @property
    def src(self) -> str:
        """The animation as a data URI (the report template's ``<img src>``)."""
        return "data:image/gif;base64," + base64.b64encode(self.gif).decode("ascii")


def cell_size(shape: tuple[int, ...]) -> int:
    return max(MIN_CELL, min(MAX_CELL, MAX_IMAGE_SIDE // max(shape)))


def episode_frames(game: Game, rollout: Rollout, max_steps: int) -> list[Image]:
    """The first ``max_steps`` clicks as frames (click outlined), then the state they lead to."""
    n = min(len(rollout.states), max_steps + 1)
    cell = cell_size(rollout.states[0].shape)
    frames = [
        game.render(
            rollout.states[t], rollout.actions[t] if t < len(rollout.actions) else None, cell
        )
        for t in range(n)
    ]
    return frames + [frames[-1]] * HOLD_FRAMES


def episode_gif(game: Game, rollout: Rollout, folder: Path, max_steps: int) -> bytes:
    path = save_gif(episode_frames(game, rollout, max_steps), folder / "clip.gif", fps=FPS)
    return path.read_bytes()


def steps_caption(rollout: Rollout, max_steps: int) -> str:
    steps = rollout.num_steps
    shown = f" (first {max_steps} shown)" if steps > max_steps else ""
    return f"{steps} step{'s' if steps != 1 else ''}{shown}"


def held_out_order(report: EvaluationReport) -> list[int]:
    """Episode indices to animate: failures first (the interesting ones), then successes."""
    n = min(len(report.episodes), len(report.rollouts))
    fails = [i for i in range(n) if not report.episodes[i].success]
    wins = [i for i in range(n) if report.episodes[i].success]
    return fails + wins


def clips(
    game: Game,
    demonstrations: Sequence[tuple[int, Rollout]],
    evaluations: Sequence[EvaluationReport],
    budget: int,
    max_steps: int,
) -> tuple[list[Clip], list[Clip], set[tuple[int, int]]]:
    """Demonstrations first, then held-out episodes round-robin over the splits."""
    demo_clips: list[Clip] = []
    held: list[Clip] = []
    shown: set[tuple[int, int]] = set()
    with tempfile.TemporaryDirectory(prefix="twolip-report-") as tmp:
        folder = Path(tmp)
        for inst, ro in demonstrations:
            if len(demo_clips) >= budget:
                break
            if not ro.states:
                continue
            demo_clips.append(
                Clip(
                    f"demonstration: instance {inst}",
                    steps_caption(ro, max_steps),
                    episode_gif(game, ro, folder, max_steps),
                    "demo",
                )
            )
        queues = [(k, held_out_order(r)) for k, r in enumerate(evaluations)]
        left = budget - len(demo_clips)
        while left > 0 and any(q for _, q in queues):
            for k, queue in queues:
                if not queue or left <= 0:
                    continue
                i = queue.pop(0)
                report, ro = evaluations[k], evaluations[k].rollouts[i]
                if not ro.states:
                    continue
                ep = report.episodes[i]
                outcome = "success" if ep.success else "failure"
                caption = f"{outcome}, {steps_caption(ro, max_steps)}"
                if ep.error:
                    caption += f"; stopped: {ep.error}"
                held.append(
                    Clip(
                        f"{report.split}: instance {ep.instance}",
                        caption,
                        episode_gif(game, ro, folder, max_steps),
                        outcome,
                    )
                )
                shown.add((k, i))
                left -= 1
    return demo_clips, held, shown
