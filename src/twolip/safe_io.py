"""Reading and writing files that may be hostile: one capped reader, one guarded JSON loader.

Every file twolip loads (models, libraries, instance files, sweep records), standard input
(:func:`read_stream`) and every JSON text it parses (LLM replies) goes through here, so a huge file (``/dev/zero``), one that never ends (a
FIFO), JSON nested 100,000 deep or a number too large for a float is one typed error naming the
file, never a hang or a traceback. Outputs go through :func:`write_text`, so an unwritable
``--out`` is one message too.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import stat
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any, BinaryIO, TextIO

from twolip.errors import OutputError, TwolipError

MAX_FILE_BYTES = 64 * 1024 * 1024
"""Largest file read (64 MiB): a learned model with thousands of features is a few MB."""

MAX_JSON_DEPTH = 64
"""Deepest nesting accepted in a JSON document; twolip's own files nest less than 10 deep."""


MAX_JSON_INT = 10**300
"""Integers beyond this cannot become floats (``float(10**400)`` raises OverflowError)."""


def read_text(
    path: str | Path,
    error: type[TwolipError],
    what: str,
    *,
    max_bytes: int = MAX_FILE_BYTES,
) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``, or ``error`` saying why not.

    The file is opened non-blocking and checked with ``fstat`` before any read, so a FIFO, a
    device or a socket is refused at once instead of blocking or streaming forever.
    """
    p = Path(path)
    if str(path) == "":
        raise error(f"expected the path of {what}, got an empty string")
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{p}: no such {what}") from None
    except OSError as exc:
        raise error(f"{p}: cannot open the {what} ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise error(f"{p}: is a directory; the {what} must be a JSON file")
        if not stat.S_ISREG(info.st_mode):
            raise error(
                f"{p}: not a regular file ({_file_kind(info.st_mode)}); the {what} must be a "
                "JSON file on disk"
            )
        if info.st_size > max_bytes:
            raise error(
                f"{p}: {info.st_size} bytes, more than the {max_bytes}-byte limit of the {what}"
            )
        # the size may change while reading: count what actually comes
        data = _read_capped(lambda n: os.read(fd, n), error, f"{p}: more", what, max_bytes)
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    return _utf8(data, error, str(p))


def read_stream(
    stream: BinaryIO,
    error: type[TwolipError],
    what: str,
    *,
    where: str = "<stdin>",
    max_bytes: int = MAX_FILE_BYTES,
) -> str:
    """The UTF-8 text of a binary ``stream`` (standard input) of at most ``max_bytes``, or
    ``error``: a stream that never ends (``< /dev/zero``) stops at the cap, as a file does."""
    try:
        data = _read_capped(stream.read, error, f"{where}: more", what, max_bytes)
    except OSError as exc:
        raise error(f"{where}: cannot read the {what} ({exc.strerror or exc})") from None
    return _utf8(data, error, where)


def _read_capped(
    read: Callable[[int], bytes], error: type[TwolipError], more: str, what: str, max_bytes: int
) -> bytes:
    chunks: list[bytes] = []
    total = 0
    while True:
        chunk = read(1 << 20)
        if not chunk:
            return b"".join(chunks)
        total += len(chunk)
        if total > max_bytes:
            raise error(f"{more} than the {max_bytes}-byte limit of the {what}")
        chunks.append(chunk)


def _utf8(data: bytes, error: type[TwolipError], where: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{where}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None


def _file_kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a plain file"


def loads(
    text: str,
    error: type[TwolipError],
    where: str,
    *,
    max_chars: int = MAX_FILE_BYTES,
    max_depth: int = MAX_JSON_DEPTH,
) -> Any:
    """``json.loads`` that raises only ``error``: for bad syntax, too much nesting, too much text,
    ``NaN``/``Infinity`` literals and integers too large for a float."""
    if len(text) > max_chars:
        raise error(f"{where}: {len(text)} characters of JSON, more than the limit of {max_chars}")
    try:
        data = json.loads(text)  # NaN and Infinity parse, and json_problem refuses them by path
    except json.JSONDecodeError as exc:
        raise error(
            f"{where}: not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    except RecursionError:
        raise error(f"{where}: JSON nested too deeply (limit {max_depth} levels)") from None
    except (ValueError, MemoryError) as exc:  # e.g. an integer literal of 10,000 digits
        raise error(f"{where}: unreadable JSON ({type(exc).__name__}: {exc})") from None
    problem = json_problem(data, max_depth)
    if problem is not None:
        raise error(f"{where}: {problem}")
    return data


def load(
    path: str | Path,
    error: type[TwolipError],
    what: str,
    *,
    max_bytes: int = MAX_FILE_BYTES,
    max_depth: int = MAX_JSON_DEPTH,
) -> Any:
    """The JSON document in the file ``path`` (see :func:`read_text` and :func:`loads`)."""
    text = read_text(path, error, what, max_bytes=max_bytes)
    return loads(text, error, str(path), max_chars=max_bytes, max_depth=max_depth)


def json_problem(data: Any, max_depth: int = MAX_JSON_DEPTH) -> str | None:
    """What makes ``data`` unsafe to hand on (nesting beyond ``max_depth``, an integer beyond
    the float range, NaN or Infinity), naming the field, or None. Iterative, so it cannot itself
    overflow the stack."""
    stack: list[tuple[Any, int, str]] = [(data, 0, "")]
    while stack:
        value, depth, at = stack.pop()
        name = f"field {at[:80]}" if at else "the document"
        if depth > max_depth:
            return f"{name}: JSON nested more than {max_depth} levels deep"
        if isinstance(value, dict):
            stack.extend((v, depth + 1, f"{at}.{k}" if at else str(k)) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, depth + 1, f"{at}[{i}]") for i, v in enumerate(value))
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_JSON_INT:
            return f"{name}: an integer of {len(str(value))} digits, too large for a number"
        elif isinstance(value, float) and not math.isfinite(value):
            shown = json.dumps(value)  # NaN, Infinity, -Infinity as written
            return f"{name}: {shown} is not a finite number (expected finite numbers only)"
    return None


def finite(value: Any) -> Any:
    """``value`` (plain JSON data) with every NaN or infinite float replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def json_default(value: Any) -> Any:
    """``json.dumps``' fallback for what a file's metadata may hold: a numpy scalar or array as
    its Python value; anything else is refused as json refuses it."""
    import numpy as np

    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")


def write_text(path: str | Path, text: str, what: str) -> None:
    """Write ``text`` to ``path`` (its folder created), or raise :class:`OutputError` saying why."""
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"expected a path to write the {what} to, got an empty string")
    with writing(p, what):
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")


def replace_text(path: str | Path, text: str, what: str) -> None:
    """Write ``text`` to ``path`` all at once: into a temporary file beside it, then renamed
    over it, so an interrupted write leaves the old file whole (a file that grows by appending,
    such as an episode file)."""
    import tempfile

    p = Path(path)
    if str(path) == "":
        raise OutputError(f"expected a path to write the {what} to, got an empty string")
    with writing(p, what):
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            os.replace(tmp, p)
        except BaseException:
            with suppress(OSError):
                os.unlink(tmp)
            raise


@contextmanager
def staged_outputs(folder: Path, names: tuple[str, ...], what: str) -> Iterator[Path]:
    """A temporary folder inside ``folder`` to write the files ``names`` into; when the block
    ends without an error they are renamed into ``folder`` together, Ctrl-C held off until the
    last is in place, so the files appear all or none (an interrupted run leaves no model
    without its report). The temporary folder is removed either way."""
    import shutil
    import tempfile

    ensure_dir(folder, what)
    with writing(folder, what):
        staging = Path(tempfile.mkdtemp(prefix=".partial-", dir=folder))
    try:
        yield staging
        with _sigint_held(), writing(folder, what):
            for name in names:
                os.replace(staging / name, folder / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


@contextmanager
def _sigint_held() -> Iterator[None]:
    """Within the block Ctrl-C is noted, not raised; raised once the block is done (in the
    main thread, where Python handles signals; elsewhere the block runs as it is)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


@contextmanager
def writing(path: Path, what: str) -> Iterator[None]:
    """Turn an error while writing ``path`` (a directory in its place, no permission, a full
    disk) into an :class:`OutputError` saying what and how to fix it; for writers other than
    :func:`write_text` (a CSV, a figure)."""
    try:
        yield
    except OutputError:
        raise
    except (OSError, UnicodeEncodeError) as exc:
        raise OutputError(
            f"cannot write the {what} to {path}: {_reason(exc)}; {_hint(path)}"
        ) from None


def ensure_dir(path: str | Path, what: str) -> Path:
    """Create the output folder ``path`` (and parents), or raise :class:`OutputError`."""
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"expected a folder for the {what}, got an empty string")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the {what} folder {p}: {_reason(exc)}; choose a folder you can write to"
        ) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write into the {what} folder {p}: permission denied; choose another folder"
        )
    return p


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return f"{type(exc).__name__}: {exc}"


def _hint(p: Path) -> str:
    if p.is_dir():
        return "it is a directory; give a file path"
    return "choose a path in a folder you can write to"


# ---------------------------------------------------------------------- terminal output
_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\ud800-\udfff\u202a-\u202e\u2066-\u2069]")
"""Control characters (ESC starts ANSI sequences; ``\\r`` rewrites the line), lone
surrogates (unprintable in UTF-8) and bidirectional overrides; tab and newline are kept."""


def terminal_safe(text: str) -> str:
    """``text`` with every character that could act on a terminal written as an escape."""
    return _UNSAFE.sub(_escape, text)


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group(0))
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


class TerminalSafeWriter(io.TextIOBase):
    """A text stream that escapes :func:`terminal_safe`'s characters on the way to ``stream``.

    A carriage return is let through (progress bars redraw with it), unless it is inside a
    line of text written at once; feature names and error messages come from untrusted code.
    """

    def __init__(self, stream: TextIO) -> None:
        super().__init__()
        self.stream = stream

    def write(self, text: str) -> int:
        if text.startswith("\r") and "\x1b" not in text:  # a progress bar redraw
            self.stream.write("\r" + terminal_safe(text[1:]))
        else:
            self.stream.write(terminal_safe(text))
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return self.stream.isatty()

    def fileno(self) -> int:
        return self.stream.fileno()

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return getattr(self.stream, "encoding", "utf-8")


@contextmanager
def terminal_safe_output() -> Iterator[None]:
    """Within the block, ``sys.stdout`` and ``sys.stderr`` escape control characters."""
    import sys

    out, err = sys.stdout, sys.stderr
    sys.stdout = TerminalSafeWriter(out)
    sys.stderr = TerminalSafeWriter(err)
    try:
        yield
    finally:
        sys.stdout, sys.stderr = out, err
