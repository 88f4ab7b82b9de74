"""Shared fixtures: the reference data recorded from the original implementation.

It lives in ``../shared/ggg/`` beside the repository (CI has it there too); set
``TWOLIP_GGG_DATA`` to read it from elsewhere. Conformance tests fail, not skip, without it.
"""

from __future__ import annotations

import json
import os
from functools import cache
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]


def ggg_dir() -> Path:
    path = Path(os.environ.get("TWOLIP_GGG_DATA", REPO.parent / "shared" / "ggg"))
    if not (path / "RULES.md").exists():
        pytest.fail(
            f"reference data not found at {path}: expected ../shared/ggg beside the repository "
            "or TWOLIP_GGG_DATA pointing at it"
        )
    return path


@cache
def load_ggg(relpath: str) -> Any:
    """Parsed JSON file under the reference data folder, e.g. ``load_ggg('layouts/Chase.json')``."""
    return json.loads((ggg_dir() / relpath).read_text())
