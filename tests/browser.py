"""Loading a local HTML file in headless Chromium, for tests of the pages twolip writes.

Uses the browser's own ``--dump-dom`` (the DOM after the load event) and its stderr log, so no
driver package is needed. Set ``TWOLIP_CHROMIUM`` to use a browser binary not on ``PATH``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
_CONSOLE = re.compile(r":CONSOLE(?:\(\d+\))?(?::\d+)?\] (.*)$")


def find_chromium() -> str | None:
    """The Chromium binary to use, or None when there is none."""
    env = os.environ.get("TWOLIP_CHROMIUM")
    if env:
        return env if Path(env).exists() else None
    for name in _NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def load_page(
    path: Path, *, timeout: float = 60.0, window: tuple[int, int] | None = None
) -> tuple[str, list[str]]:
    """``(dom, console)``: the serialized DOM after load and every console message it printed.

    Chromium's stderr log prints ``console.log`` and uncaught errors at the same level, so all
    console messages are returned; a page that logs nothing can treat each one as an error.
    """
    binary = find_chromium()
    if binary is None:
        raise FileNotFoundError("no Chromium found (install it: apt-get install -y chromium)")
    with tempfile.TemporaryDirectory(prefix="twolip-chromium-") as profile:
        proc = subprocess.run(
            [
                binary,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                "--enable-logging=stderr",
                "--v=0",
                *([f"--window-size={window[0]},{window[1]}"] if window else []),
                "--dump-dom",
                Path(path).resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
    if proc.returncode != 0 or not proc.stdout.strip():
        raise RuntimeError(
            f"chromium exited with {proc.returncode} loading {path}:\n{proc.stderr[-2000:]}"
        )
    console = [m.group(1) for line in proc.stderr.splitlines() if (m := _CONSOLE.search(line))]
    console += [
        line for line in proc.stderr.splitlines() if "Uncaught" in line and ":CONSOLE" not in line
    ]
    return proc.stdout, console


_MEASURE = (
    "<script>window.addEventListener('load', function () {"
    " var e = document.documentElement;"
    " document.body.dataset.pageHeight = e.scrollHeight;"
    " document.body.dataset.pageWidth = e.scrollWidth;"
    " document.body.dataset.viewWidth = e.clientWidth; });</script>"
)


def page_size(path: Path, *, window: tuple[int, int] = (1280, 800)) -> dict[str, int]:
    """The laid-out page's ``height`` and ``width`` (scroll sizes) and the viewport's
    ``view_width``, in CSS pixels, in a window of ``window`` (details folded, as loaded).

    Measured on a copy of the page with its Content-Security-Policy removed and one measuring
    script added, so the page itself is unchanged."""
    text = Path(path).read_text(encoding="utf-8")
    text = re.sub(r'<meta http-equiv="Content-Security-Policy"[^>]*>', "", text, count=1)
    text = text.replace("</body>", _MEASURE + "</body>", 1)
    with tempfile.TemporaryDirectory(prefix="twolip-measure-") as folder:
        copy = Path(folder) / "page.html"
        copy.write_text(text, encoding="utf-8")
        dom, _ = load_page(copy, window=window)
    found = {
        key: int(value)
        for key, value in re.findall(r'data-(page-height|page-width|view-width)="(\d+)"', dom)
    }
    if len(found) != 3:
        raise RuntimeError("the page did not report its size (its load event never ran)")
    return {
        "height": found["page-height"],
        "width": found["page-width"],
        "view_width": found["view-width"],
    }
