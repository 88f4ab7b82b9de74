"""Episode files: demonstrations recorded by a person, an agent or the expert, as JSON.

The format (``"format": "twolip-episodes"``, version 1)::

    {"format": "twolip-episodes", "version": 1, "task": "FlagRun",
     "episodes": [{"id": 0, "grid": [["empty", "robot", ...], ...],
                   "actions": [[5, 11], [5, 11]],
                   "metadata": {"recorded_by": "expert", "instance": 0}}]}

``grid`` is the episode's first state (token names, row 0 at the top), ``actions`` its clicks
``[row, col]`` in order, ``id`` a whole number unique in the file (default: the episode's
position), ``metadata`` anything JSON. Every episode is replayed on load: a grid the game
refuses, a click that is not two whole numbers, off the grid, refused by the game, past the end
of the game or past its horizon stops the load with :class:`~twolip.errors.EpisodeFileError`
naming the file, the episode and the step, so nothing is learned from a file that did not
validate whole. :class:`RecordEpisodes` writes such files from a gymnasium environment.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium

from twolip import safe_io
from twolip.data import Demonstration
from twolip.errors import EpisodeFileError, InvalidSettingsError, TwolipError, UnknownTaskError
from twolip.games import CodeGrid, Game, get_game, resolve_task
from twolip.games.grids import as_cell
from twolip.progress import log

FORMAT = "twolip-episodes"
VERSION = 1


class EpisodeSet(list[Demonstration]):
    """The validated episodes of one file, as demonstrations in file order (a list), with the
    task, each episode's metadata, and where they came from."""

    def __init__(
        self,
        task: str,
        episodes: Iterable[Demonstration] = (),
        metadata: Iterable[dict[str, Any]] = (),
        source: str = "",
    ) -> None:
        super().__init__(episodes)
        self.task = task
        self.metadata: list[dict[str, Any]] = list(metadata)
        self.source = source
        """Where they came from (the file's path), for messages and the model's record."""
        self.sha256 = ""
        """The file's SHA-256, which a model learned from it records."""

    @property
    def ids(self) -> list[int]:
        return [d.instance_id for d in self]


def episode_record(
    game: Game, demo: Demonstration, metadata: dict[str, Any] | None = None
) -> dict[str, Any]:
    """One episode as the file stores it."""
    record: dict[str, Any] = {
        "id": int(demo.instance_id),
        "grid": game.decode(demo.states[0]).tolist(),
        "actions": [[int(r), int(c)] for r, c in demo.actions],
    }
    if metadata:
        record["metadata"] = metadata
    return record


def episodes_text(task: str, records: Sequence[dict[str, Any]]) -> str:
    """The file's text: one episode per line, so a file of many stays readable and diffable."""
    head = json.dumps({"format": FORMAT, "version": VERSION, "task": task})
    lines = [json.dumps(r, allow_nan=False, default=safe_io.json_default) for r in records]
    body = ",\n  ".join(lines)
    return head[:-1] + ', "episodes": [\n  ' + body + "\n]}\n"


def save_episodes(
    path: str | Path,
    task: str,
    demos: Iterable[Demonstration],
    metadata: Sequence[dict[str, Any] | None] | None = None,
) -> Path:
    """Write ``demos`` of ``task`` as an episode file (replayed first, as a load would: a file
    written here always loads)."""
    game = get_game(task)
    demos = list(demos)
    metas = list(metadata) if metadata is not None else [None] * len(demos)
    if len(metas) != len(demos):
        raise InvalidSettingsError(f"got {len(demos)} episodes but {len(metas)} metadata entries")
    records = [episode_record(game, d, m) for d, m in zip(demos, metas, strict=True)]
    text = episodes_text(task, records)
    parse_episodes(json.loads(text), str(path))  # refuses what a load would refuse
    safe_io.replace_text(path, text, "episode file")
    return Path(path)


def load_episodes(path: str | Path, task: str | None = None) -> EpisodeSet:
    """Read and replay an episode file; ``task``, when given, must be the file's."""
    p = Path(path)
    data = safe_io.load(p, EpisodeFileError, "episode file")
    episodes = parse_episodes(data, str(p))
    if task is not None and episodes.task != task:
        raise EpisodeFileError(
            f"{p}: holds episodes of {episodes.task}, not of {task}; learn {episodes.task} from "
            "it, or record episodes of this task"
        )
    episodes.sha256 = hashlib.sha256(p.read_bytes()).hexdigest()
    return episodes


def parse_episodes(data: Any, where: str, *, warn_unfinished: bool = True) -> EpisodeSet:
    """The episodes of a parsed file, each replayed; :class:`EpisodeFileError` otherwise.
    An episode that ends before the game is won is kept, with a warning."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise EpisodeFileError(
            f'{where}: not a twolip episode file (expected a JSON object with "format": "{FORMAT}")'
        )
    if data.get("version") != VERSION:
        raise EpisodeFileError(
            f"{where}: episode file version {data.get('version')!r}; this twolip reads version "
            f"{VERSION}"
        )
    unknown = sorted(set(data) - {"format", "version", "task", "episodes", "metadata"})
    if unknown:
        raise EpisodeFileError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}")
    raw_task = data.get("task")
    if not isinstance(raw_task, str):
        raise EpisodeFileError(f"{where}: 'task' must be a task name, got {raw_task!r:.60}")
    try:
        task = resolve_task(raw_task)
    except UnknownTaskError as exc:
        raise EpisodeFileError(f"{where}: {exc}") from None
    game = get_game(task)
    items = data.get("episodes")
    if not isinstance(items, list) or not items:
        raise EpisodeFileError(f"{where}: 'episodes' must be a non-empty list of episodes")
    out = EpisodeSet(task, source=where)
    for pos, item in enumerate(items):
        demo, meta = _replay(game, item, pos, where, set(out.ids))
        out.append(demo)
        out.metadata.append(meta)
    unfinished = [d.instance_id for d in out if not d.success]
    if unfinished and warn_unfinished:
        log.warning(
            "%s: episode(s) %s end before the game is won; they are learned from as they are",
            where,
            ", ".join(map(str, unfinished[:10])),
        )
    return out


def _replay(
    game: Game, item: Any, pos: int, where: str, taken: set[int]
) -> tuple[Demonstration, dict[str, Any]]:
    if not isinstance(item, dict):
        raise EpisodeFileError(
            f"{where}: episode #{pos}: expected an object with 'grid' and 'actions'"
        )
    unknown = sorted(set(item) - {"id", "grid", "actions", "metadata"})
    if unknown:
        raise EpisodeFileError(
            f"{where}: episode #{pos}: unknown field(s) {', '.join(map(repr, unknown))}"
        )
    ident = item.get("id", pos)
    if not isinstance(ident, int) or isinstance(ident, bool) or not 0 <= ident < 2**31:
        raise EpisodeFileError(
            f"{where}: episode #{pos}: 'id' must be a whole number 0..2^31-1, got {ident!r:.40}"
        )
    if ident in taken:
        raise EpisodeFileError(
            f"{where}: episode #{pos}: id {ident} is used twice; ids must be unique"
        )
    name = f"{where}: episode {ident}"
    meta = item.get("metadata", {})
    if not isinstance(meta, dict):
        raise EpisodeFileError(f"{name}: 'metadata' must be an object")
    if "grid" not in item:
        raise EpisodeFileError(f"{name}: no 'grid' (the episode's first state)")
    try:
        codes = game.validate(item["grid"])
    except TwolipError as exc:
        raise EpisodeFileError(f"{name}: the grid: {exc}") from None
    actions = item.get("actions")
    if not isinstance(actions, list) or not actions:
        raise EpisodeFileError(f"{name}: 'actions' must be a non-empty list of clicks [row, col]")
    if len(actions) > game.horizon:
        raise EpisodeFileError(
            f"{name}: {len(actions)} clicks, more than {game.name}'s horizon of {game.horizon} steps"
        )
    states: list[CodeGrid] = []
    clicks: list[tuple[int, int]] = []
    won = done = False
    state = codes
    for t, raw in enumerate(actions):
        at = f"{name}, step {t}"
        if t and done:
            raise EpisodeFileError(
                f"{at}: the click {raw!r:.40} comes after the game ended at step {t - 1}"
            )
        cell = as_cell(raw) if isinstance(raw, list | tuple) else None
        if cell is None:
            raise EpisodeFileError(
                f"{at}: expected a click [row, col] of two whole numbers, got {raw!r:.40}"
            )
        h, w = state.shape
        if not (0 <= cell[0] < h and 0 <= cell[1] < w):
            raise EpisodeFileError(
                f"{at}: the click {list(cell)} is off the {h}x{w} grid (rows 0..{h - 1}, columns 0..{w - 1})"
            )
        try:
            nxt, reward, done = game.step_codes(state, cell)
        except TwolipError as exc:
            raise EpisodeFileError(
                f"{at}: the game refuses the click {list(cell)}: {exc}"
            ) from None
        states.append(state)
        clicks.append(cell)
        won = won or float(reward) > 0
        state = nxt
    return Demonstration(ident, states, clicks, won), meta


def expert_episodes(
    game: Game, instance_ids: Sequence[int]
) -> tuple[list[Demonstration], list[dict[str, Any]]]:
    """The expert's demonstrations on canonical instances, with metadata saying so."""
    from twolip.data import collect_demonstrations

    demos = collect_demonstrations(game, instance_ids)
    return demos, [{"recorded_by": "expert", "instance": d.instance_id} for d in demos]


# ------------------------------------------------------------------------------ recording
class RecordEpisodes(gymnasium.Wrapper[Any, Any, Any, Any]):
    """Record the episodes played in a twolip environment to an episode file.

    Wrap any ``twolip/<Task>-v0`` environment (or :class:`~twolip.games.env.GridGameEnv`);
    each episode, from ``reset`` to its last click, is written when it ends (terminated or
    truncated) and when the wrapper is closed, the whole file rewritten each time so it is
    complete after every episode::

        env = RecordEpisodes(gymnasium.make("twolip/FlagRun-v0", instance=3), "runs/mine.json")
    """

    def __init__(
        self, env: gymnasium.Env[Any, Any], path: str | Path, metadata: dict[str, Any] | None = None
    ) -> None:
        super().__init__(env)
        game = getattr(env.unwrapped, "game", None)
        if not isinstance(game, Game):
            raise InvalidSettingsError("RecordEpisodes wraps a twolip environment (GridGameEnv)")
        self.game: Game = game
        self.path = Path(path)
        self.metadata = dict(metadata or {})
        self.records: list[dict[str, Any]] = []
        self._start: CodeGrid | None = None
        self._clicks: list[list[int]] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._flush()
        obs, info = self.env.reset(**kwargs)
        self._start = self.game.encode(info["grid"])
        self._clicks = []
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        cell = as_cell(action)
        if cell is not None:
            self._clicks.append([cell[0], cell[1]])
        if terminated or truncated:
            self._flush()
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self._flush()
        super().close()

    def _flush(self) -> None:
        """Write the episode in progress (if it made a click) and the file."""
        if self._start is None or not self._clicks:
            return
        record: dict[str, Any] = {
            "id": len(self.records),
            "grid": self.game.decode(self._start).tolist(),
            "actions": self._clicks,
        }
        if self.metadata:
            record["metadata"] = self.metadata
        self.records.append(record)
        self._start, self._clicks = None, []
        safe_io.replace_text(self.path, episodes_text(self.game.name, self.records), "episode file")
