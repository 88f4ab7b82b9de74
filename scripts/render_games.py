"""Write one picture per task (canonical instance 0, expert's first click outlined) for the README.

Run: python scripts/render_games.py [--out docs/images]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from PIL import Image

from twolip.games import BUILT_IN, get_game


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("docs/images"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for task in BUILT_IN:
        game = get_game(task)
        codes = game.canonical_codes()[0]
        img = game.render(codes, action=game.expert_codes(codes))
        path = args.out / f"{task}.png"
        Image.fromarray(img).save(path, optimize=True)
        print(f"wrote {path} ({img.shape[1]}x{img.shape[0]})")


if __name__ == "__main__":
    main()
