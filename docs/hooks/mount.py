"""mkdocs hooks: serve the result figures, the study tables and the changelog, which live outside
docs/ (the reproduce script and the study scripts write them where the code keeps its results),
as ``figures/...``, ``studies/...`` and ``changelog.md`` of the site, so pages link to them like
any other file; and drop reStructuredText role prefixes from the API pages."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]
MOUNTS = (
    ("results", "figures", ("**/*.png", "**/*.svg")),
    ("studies/results", "studies", ("*.md",)),
)
"""(folder, where the site serves it, which files): the study tables at the folder's top only
(a study's own notes below it link into the repository, not the site)."""


_ROLE = re.compile(r"~?:(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const):(?=<code)")


def on_page_content(html: str, **_: Any) -> str:
    """Docstrings cross-reference in reStructuredText roles (``:class:`Policy```); the API
    pages show the name alone."""
    return _ROLE.sub("", html)


def on_files(files: Files, config: Any) -> Files:
    for source, target, patterns in MOUNTS:
        base = ROOT / source
        for pattern in patterns:
            for path in sorted(base.glob(pattern)):
                uri = f"{target}/{path.relative_to(base).as_posix()}"
                files.append(File.generated(config, uri, abs_src_path=str(path)))
    files.append(
        File.generated(config, "changelog.md", abs_src_path=str(ROOT / "CHANGELOG.md"))
    )
    return files
