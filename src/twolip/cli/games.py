"""Commands on games: list and check them, draw an instance, record an episode."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any, TextIO

from twolip.errors import TwolipError, UsageError


def cmd_games_list(args: argparse.Namespace) -> int:
    from twolip.games import task_names
    from twolip.games.registry import env_id, game_spec

    names = task_names()
    width = max(len(n) for n in names)
    for name in names:
        spec = game_spec(name)
        print(f"{name:<{width}}  {env_id(name):<{width + 11}}  {spec.origin}: {spec.target}")
    return 0


def cmd_games_check(args: argparse.Namespace) -> int:
    from twolip.games import check_game

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_game(args.task, generated=args.generated, seed=args.seed)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    print(f"{args.task}: passes every check of the game contract")
    return 0


def _start(args: argparse.Namespace) -> Any:
    """The code grid an episode starts from: a canonical instance, or one of an instance file."""
    from twolip.games import get_game, load_instances

    game = get_game(args.task)
    if args.instances is not None:
        inst = load_instances(args.instances)
        if inst.task != args.task:
            raise UsageError(f"{args.instances} holds {inst.task} instances, not {args.task}")
        wanted = inst.ids[0] if args.id is None else args.id
        if wanted not in inst.ids:
            raise UsageError(f"{args.instances} has no instance id {wanted}; it has {inst.ids}")
        return inst.codes[inst.ids.index(wanted)], f"{args.instances} id {wanted}"
    if args.id is not None:
        raise UsageError("--id picks an instance of --instances FILE; add --instances")
    canonical = game.canonical_codes()
    if not 0 <= args.instance < len(canonical):
        raise UsageError(
            f"{args.task} has canonical instances 0..{len(canonical) - 1}, got {args.instance}"
        )
    return canonical[args.instance], f"canonical instance {args.instance}"


def add_start_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--instance", type=int, default=0, help="canonical instance (default 0)")
    p.add_argument("--instances", type=Path, metavar="FILE", help="an instance file instead")
    p.add_argument("--id", type=int, help="the instance id in --instances (default: the first)")


def cmd_render(args: argparse.Namespace) -> int:
    from twolip.games import get_game, rollout_codes
    from twolip.games.render import render_rollout, save_gif

    game = get_game(args.task)
    codes, where = _start(args)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; pass --force to overwrite it")
    if out.suffix.lower() == ".gif":
        ro = rollout_codes(game, codes, game.expert_codes, game.horizon)
        save_gif(render_rollout(game, ro), out)
        print(f"wrote the expert's {ro.num_steps} clicks on {args.task} {where} to {out}")
        return 0
    if out.suffix.lower() != ".png":
        raise UsageError(
            f"--out must end in .png (the instance) or .gif (the expert playing it), got {out}"
        )
    from PIL import Image

    from twolip import safe_io

    with safe_io.writing(out, "picture"):
        out.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(game.render(codes)).save(out, format="PNG")
    print(f"wrote {args.task} {where} to {out}")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    """Play one episode from typed clicks (or let the expert play it) into an episode file."""
    from twolip import safe_io
    from twolip.episodes import episode_record, episodes_text, load_episodes
    from twolip.games import get_game

    game = get_game(args.task)
    out = Path(args.out)
    earlier: list[dict[str, Any]] = []
    if out.exists():
        if not args.append:
            raise UsageError(f"{out} exists; pass --append to add the episode to it")
        held = load_episodes(out, args.task)
        earlier = [episode_record(game, d, m) for d, m in zip(held, held.metadata, strict=True)]
    codes, where = _start(args)
    if args.expert:
        clicks: list[tuple[int, int]] = _expert_clicks(game, codes)
        recorded_by = "expert"
    elif args.clicks is not None:
        clicks = _play(game, codes, _parse_clicks(args.clicks), sys.stdout, strict=True)
        recorded_by = "typed clicks"
    else:
        clicks = _play(game, codes, _typed(sys.stdin, sys.stdout), sys.stdout, strict=False)
        recorded_by = "a person"
    if not clicks:
        print("no click made; nothing recorded", file=sys.stderr)
        return 2
    from twolip.data import Demonstration

    ident = max((int(r["id"]) for r in earlier), default=-1) + 1
    record = episode_record(
        game,
        Demonstration(ident, [codes], clicks, False),
        {"recorded_by": recorded_by, "start": where},
    )
    safe_io.replace_text(out, episodes_text(args.task, [*earlier, record]), "episode file")
    load_episodes(out, args.task)  # what learning will read: refuse now if it would not load
    print(f"recorded episode {ident} ({len(clicks)} clicks, {where}) in {out}")
    return 0


def _expert_clicks(game: Any, codes: Any) -> list[tuple[int, int]]:
    from twolip.games import rollout_codes

    return list(rollout_codes(game, codes, game.expert_codes, game.horizon).actions)


def _parse_clicks(text: str) -> list[str]:
    """``"5,11 5,11"`` or ``"5 11; 5 11"`` as one click per item."""
    items = [part.strip() for part in text.replace(";", " ").split()]
    return [item for item in items if item]


MAX_TYPED_LINE = 200
"""The longest line a typed click may take (``row col`` is a few characters)."""


def _typed(stream: TextIO, out: TextIO) -> Any:
    """The clicks typed on ``stream``, one a line, read as any input is: capped (a line of
    :data:`MAX_TYPED_LINE` characters, all lines together the file cap), so ``< /dev/zero``
    is one message, never a line growing until memory runs out."""
    from twolip import safe_io

    taken = 0
    while True:
        out.write("click (row col, or q to stop): ")
        out.flush()
        line = stream.readline(MAX_TYPED_LINE + 1)
        taken += len(line)
        if len(line) > MAX_TYPED_LINE:
            raise UsageError(
                f"standard input: a line of more than {MAX_TYPED_LINE} characters; expected a "
                "click as 'row col' per line (or q to stop)"
            )
        if taken > safe_io.MAX_FILE_BYTES:
            raise UsageError(
                f"standard input: more than the {safe_io.MAX_FILE_BYTES}-byte limit of typed "
                "clicks; expected a click as 'row col' per line (or q to stop)"
            )
        if not line:
            out.write("\n")
            return
        line = line.strip()
        if line.lower() in ("q", "quit", "exit"):
            return
        if line:
            yield line


def _cell(text: str) -> tuple[int, int] | None:
    parts = text.replace(",", " ").split()
    if len(parts) != 2:
        return None
    try:
        return int(parts[0]), int(parts[1])
    except ValueError:
        return None


def _play(
    game: Any, codes: Any, inputs: Any, out: TextIO, *, strict: bool
) -> list[tuple[int, int]]:
    """Apply clicks until the game ends or the horizon; a bad click is refused (``strict``:
    the command stops, else the person is asked again). The board is shown after each click
    when a person plays."""
    clicks: list[tuple[int, int]] = []
    state = codes
    if not strict:
        _show(game, state, out)
    try:
        for text in inputs:
            cell = _cell(text)
            h, w = state.shape
            problem = None
            if cell is None:
                problem = f"expected a click as two whole numbers 'row col', got {text!r}"
            elif not (0 <= cell[0] < h and 0 <= cell[1] < w):
                problem = f"{cell} is off the {h}x{w} grid (rows 0..{h - 1}, columns 0..{w - 1})"
            else:
                try:
                    nxt, reward, done = game.step_codes(state, cell)
                except TwolipError as exc:
                    problem = f"the game refuses {cell}: {exc}"
            if problem is not None:
                if strict:
                    raise UsageError(f"--clicks, click {len(clicks)}: {problem}")
                out.write(f"  {problem}\n")
                continue
            assert cell is not None
            clicks.append(cell)
            state = nxt
            if not strict:
                _show(game, state, out)
            if done:
                out.write(f"the game ended after {len(clicks)} clicks (reward {reward:g})\n")
                break
            if len(clicks) >= game.horizon:
                out.write(f"the horizon of {game.horizon} clicks is reached\n")
                break
    except KeyboardInterrupt:  # keep what was played
        out.write("\n")
    return clicks


def _show(game: Any, codes: Any, out: TextIO) -> None:
    header = "    " + "".join(str(c % 10) for c in range(codes.shape[1]))
    lines = [header] + [f"{r:>3} {line}" for r, line in enumerate(game.to_text(codes).splitlines())]
    legend = ", ".join(f"{sym} {tok}" for sym, tok in game.legend().items())
    out.write("\n".join(lines) + f"\n    ({legend})\n")
