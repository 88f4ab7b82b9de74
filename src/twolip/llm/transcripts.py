"""Transcripts of LLM conversations: one writer for the proposer and the baselines.

A run that asked an LLM should leave every prompt and reply on disk for reading afterwards; a
folder of None writes nothing. Writing fails loudly (a :class:`TranscriptError`) because a
missing transcript would make a result impossible to audit.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from twolip.errors import TranscriptError

_ERRORS = "backslashreplace"
"""A reply holding a lone surrogate (not UTF-8) is written as its escape (``\\ud800``), which
a JSON reader decodes back to the same text, rather than ending the run."""


class TranscriptWriter:
    """Appends JSON records to ``folder/file_name`` (JSONL) and writes readable side files.

    Construction touches no file; the folder is made on the first write.
    """

    def __init__(self, folder: Path | None, file_name: str, label: str) -> None:
        self.folder = Path(folder) if folder is not None else None
        self.file_name = file_name
        self.label = label

    def record(self, record: dict[str, Any]) -> None:
        """One JSON line in the transcript file."""
        self._append(self.file_name, json.dumps(record, ensure_ascii=False) + "\n")

    def write_text(self, name: str, text: str, *, append: bool = False) -> None:
        """A readable side file beside the transcript (replaced, or appended to)."""
        if append:
            self._append(name, text)
        else:
            self._do(lambda folder: (folder / name).write_text(text, "utf-8", _ERRORS))

    def _append(self, name: str, text: str) -> None:
        def write(folder: Path) -> None:
            with (folder / name).open("a", encoding="utf-8", errors=_ERRORS) as fh:
                fh.write(text)

        self._do(write)

    def _do(self, write: Callable[[Path], object]) -> None:
        if self.folder is None:
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            write(self.folder)
        except OSError as exc:
            raise TranscriptError(
                f"cannot write the {self.label} transcript to {self.folder}: {exc}; pass a "
                "writable transcript_dir (or None for no transcript)"
            ) from exc
