"""Rendering: sprite shapes and uniqueness, tiling, the click outline, GIF and PNG output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from twolip.errors import InvalidActionError, InvalidSettingsError
from twolip.games import Sprite, get_game, rollout_codes, task_names
from twolip.games.render import render_codes, render_rollout, save_frames_png, save_gif
from twolip.games.sprites import CELL, default_sprites


@pytest.mark.parametrize("task", task_names())
def test_every_token_of_a_game_looks_different(task: str) -> None:
    game = get_game(task)
    seen: dict[bytes, str] = {}
    for tok in game.tokens:
        img = game.sprite(tok)
        assert img.shape == (CELL, CELL, 3) and img.dtype == np.uint8
        assert not img.flags.writeable
        assert img.tobytes() not in seen, f"{tok} looks like {seen[img.tobytes()]}"
        seen[img.tobytes()] = tok


def test_default_sprites_are_distinct_and_the_background_is_plain() -> None:
    sprites = default_sprites(40)
    pictures = {s.image().tobytes() for s in sprites}
    assert len(pictures) == 40
    assert sprites[0].layers == ()


def test_a_game_draws_its_declared_sprites_and_defaults_for_the_rest() -> None:
    game = get_game("FlagRun")
    assert game.sprites[game.code["flag"]] == Sprite.of("triangle", "#d62728")
    assert game.sprites[0] == default_sprites(1)[0]


def test_sprite_of_refuses_an_unknown_shape_or_colour() -> None:
    with pytest.raises(InvalidSettingsError, match="unknown sprite shape 'blob'; expected one of"):
        Sprite.of("blob", "#ffffff")
    with pytest.raises(InvalidSettingsError, match="colour '#rrggbb'"):
        Sprite.of("circle", "red")


def test_arrows_point_the_right_way() -> None:
    chase = get_game("Chase")
    right, left = chase.sprite("right_arrow"), chase.sprite("left_arrow")
    up, down = chase.sprite("up_arrow"), chase.sprite("down_arrow")
    inner = (slice(1, -1), slice(1, -1))  # skip the grid lines on the top and left edges
    assert np.array_equal(left[inner], right[inner][:, ::-1])
    assert np.array_equal(up[inner], down[inner][::-1, :])
    assert np.array_equal(down[inner], np.rot90(right, k=-1)[inner])
    # The head (the wide end) is on the pointing side: more purple on the right half of ">".
    purple = (right[..., 0] < 160) & (right[..., 2] > 150)
    assert purple[:, CELL // 2 :].sum() > purple[:, : CELL // 2].sum()


def test_render_tiles_sprites_and_outlines_the_click() -> None:
    game = get_game("Chase")
    codes = game.canonical_codes()[1]
    h, w = codes.shape
    img = render_codes(game.sprites, codes)
    assert img.shape == (h * CELL, w * CELL, 3)
    assert img.dtype == np.uint8
    r, c = 5, 3  # the rabbit
    cell = img[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL]
    assert np.array_equal(cell[:-1, :-1], game.sprite("target")[:-1, :-1])
    clicked = render_codes(game.sprites, codes, action=(r, c))
    diff = np.argwhere((clicked != img).any(axis=2))
    assert len(diff) > 0
    assert diff[:, 0].min() >= r * CELL
    assert diff[:, 0].max() < (r + 1) * CELL
    assert diff[:, 1].min() >= c * CELL
    assert diff[:, 1].max() < (c + 1) * CELL
    assert np.array_equal(game.render(game.decode(codes), (r, c)), clicked)


def test_render_refuses_bad_input() -> None:
    sprites = get_game("Chase").sprites
    with pytest.raises(ValueError, match=r"0\.\.8"):
        render_codes(sprites, np.full((2, 2), 9, dtype=np.int8))
    with pytest.raises(ValueError, match="2-D"):
        render_codes(sprites, np.zeros(3, dtype=np.int8))
    with pytest.raises(ValueError, match="off the"):
        render_codes(sprites, np.zeros((2, 2), dtype=np.int8), action=(2, 0))


@pytest.mark.parametrize(
    "action", [(1,), "ab", "12", (True, 0), (np.True_, 0), (0.5, 0), (0, 1, 2), 3]
)
def test_render_refuses_an_action_that_is_not_a_cell(action: object) -> None:
    game = get_game("Chase")
    grid = game.canonical_instances()[0]
    with pytest.raises(InvalidSettingsError, match="expected an action \\(row, col\\) of two"):
        game.render(grid, action)  # type: ignore[arg-type]
    with pytest.raises(InvalidActionError, match="expected an action \\(row, col\\) of two"):
        game.check_action(game.encode(grid), action)
    assert np.array_equal(game.render(grid, (np.int64(1), 2.0)), game.render(grid, (1, 2)))


def _frames() -> list[np.ndarray]:
    game = get_game("Chase")
    ro = rollout_codes(game, game.canonical_codes()[11], game.expert_codes)
    return render_rollout(game, ro)


def test_render_rollout_has_one_frame_per_state() -> None:
    game = get_game("Chase")
    ro = rollout_codes(game, game.canonical_codes()[11], game.expert_codes)
    frames = render_rollout(game, ro)
    assert len(frames) == len(ro.states) == ro.num_steps + 1
    assert np.array_equal(frames[-1], game.render(ro.states[-1]))
    assert np.array_equal(frames[0], game.render(ro.states[0], ro.actions[0]))


def test_save_gif(tmp_path: Path) -> None:
    frames = _frames()
    path = save_gif(frames, tmp_path / "sub" / "chase.gif", fps=5)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.size == (frames[0].shape[1], frames[0].shape[0])
        assert 1 < getattr(im, "n_frames", 1) <= len(frames)
        assert im.info["duration"] == 200
    with pytest.raises(ValueError, match="fps"):
        save_gif(frames, tmp_path / "x.gif", fps=0)
    with pytest.raises(ValueError, match="no frames"):
        save_gif([], tmp_path / "x.gif")
    with pytest.raises(ValueError, match="must match"):
        save_gif([frames[0], frames[0][:-1]], tmp_path / "x.gif")


def test_save_frames_png(tmp_path: Path) -> None:
    frames = _frames()
    paths = save_frames_png(frames, tmp_path / "frames")
    assert [p.name for p in paths[:2]] == ["frame_0000.png", "frame_0001.png"]
    assert len(paths) == len(frames)
    with Image.open(paths[3]) as im:
        assert np.array_equal(np.asarray(im.convert("RGB")), frames[3])
