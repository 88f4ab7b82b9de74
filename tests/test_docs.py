"""The README and the docs: short, linked, current, and about the software, not its history."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HISTORY = re.compile(
    r"\bsessions? \d+|\bsession's\b|\bsince session\b|\bissues? #?\d+|\bin this session\b",
    re.IGNORECASE,
)
"""Words that narrate the project's own development: history belongs in CHANGELOG.md."""
TEXT_SUFFIXES = {".py", ".md", ".txt", ".toml", ".yml", ".yaml", ".cfg", ".sh", ".html", ""}
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)|<img src=\"([^\"]+)\"")


def tracked_files() -> list[Path]:
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=False
    ).stdout.decode()
    if not listed:
        pytest.skip("not a git checkout (an sdist): the tracked files are unknown")
    return [ROOT / name for name in listed.split("\0") if name]


def test_no_tracked_text_narrates_the_projects_history() -> None:
    hits = []
    for path in tracked_files():
        if path.name == "CHANGELOG.md" or path.suffix not in TEXT_SUFFIXES or not path.is_file():
            continue
        if path == Path(__file__).resolve():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if HISTORY.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert not hits, "history words (move them to CHANGELOG.md):\n" + "\n".join(hits[:40])


def test_the_history_pattern_catches_what_it_should() -> None:
    for text in ("since session 9", "Session 12 added", "issue 13's target", "see issue #4"):
        assert HISTORY.search(text), text
    for text in ("an HTTP session", "requests.Session()", "the issue tracker"):
        assert not HISTORY.search(text), text


def test_the_readme_is_short() -> None:
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200


@pytest.mark.parametrize("page", ["README.md", "CHANGELOG.md", "CONTRIBUTING.md"])
def test_relative_links_resolve(page: str) -> None:
    text = (ROOT / page).read_text(encoding="utf-8")
    broken = []
    for match in LINK.finditer(text):
        target = match.group(1) or match.group(2)
        if re.match(r"[a-z]+:", target):
            continue  # an absolute URL: no network in the tests
        if not (ROOT / target).exists():
            broken.append(target)
    assert not broken, f"{page} links to missing files: {broken}"


def test_generated_pages_are_current() -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_docs_pages.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
