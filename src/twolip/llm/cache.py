"""SQLite cache of LLM replies, so reruns cost nothing and offline runs are reproducible.

One row per request key. The file is shared by every process of an experiment: the database
runs in WAL mode with a busy timeout and every write is a single autocommit statement, so
concurrent writers wait for each other instead of failing or losing rows. The first reply
stored under a key wins; later writes of the same key are ignored, so every reader of a key
sees the same text.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from twolip.errors import CacheFileError

SCHEMA_VERSION = 1
BUSY_TIMEOUT_S = 60.0

_SCHEMA = """
CREATE TABLE IF NOT EXISTS responses (
    key TEXT PRIMARY KEY,
    model TEXT NOT NULL,
    request TEXT NOT NULL,
    response TEXT NOT NULL,
    prompt_tokens INTEGER NOT NULL,
    completion_tokens INTEGER NOT NULL,
    created TEXT NOT NULL
)
"""


@dataclass(frozen=True)
class CachedResponse:
    """One stored reply and the request that produced it."""

    key: str
    model: str
    request: dict[str, Any]
    text: str
    prompt_tokens: int
    completion_tokens: int
    created: str  # ISO 8601, UTC


class ResponseCache:
    """A key -> reply store in one SQLite file, safe to share between threads and processes."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._writable = False
        self._read_only = False  # opened read-only: the file or its folder cannot be written
        self._conn: sqlite3.Connection | None = self._open()

    def _open(self) -> sqlite3.Connection:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            conn = self._connect(str(self.path), uri=False)
        except (OSError, sqlite3.Error) as exc:
            raise self._error("cannot open", exc) from exc
        try:
            self._setup(conn)
        except sqlite3.Error as exc:
            conn.close()
            if self.path.is_file() and ("readonly" in str(exc) or not self._folder_writable()):
                return self._open_read_only(exc)
            raise self._error("cannot use", exc) from exc
        self._read_only = not self._folder_writable() or not os.access(self.path, os.W_OK)
        return conn

    def _folder_writable(self) -> bool:
        return os.access(self.path.parent, os.W_OK)

    @staticmethod
    def _connect(target: str, *, uri: bool) -> sqlite3.Connection:
        return sqlite3.connect(
            target,
            uri=uri,
            timeout=BUSY_TIMEOUT_S,
            isolation_level=None,  # autocommit: each statement is its own transaction
            check_same_thread=False,  # guarded by self._lock
        )

    def _open_read_only(self, why: sqlite3.Error) -> sqlite3.Connection:
        """A cache in a read-only folder (a shared, archived or mounted copy) still answers.

        WAL mode needs its ``-shm`` file, which such a folder cannot hold; SQLite can read the
        file without it as immutable, which is safe only when no write-ahead log holds rows
        that are not yet in the file. Writes then fail with a clear message (``put``,
        :meth:`check_writable`).
        """
        uri = f"{self.path.resolve().as_uri()}?mode=ro"
        wal = self.path.with_name(self.path.name + "-wal")
        tries = [uri] if wal.exists() and wal.stat().st_size else [uri, uri + "&immutable=1"]
        last: BaseException = why
        for target in tries:
            conn = self._connect(target, uri=True)
            try:
                conn.execute("SELECT COUNT(*) FROM responses").fetchone()
                _check_version(conn)
            except sqlite3.DatabaseError as exc:
                conn.close()
                if "schema version" in str(exc):
                    raise self._error("cannot use", exc) from exc
                last = exc
                continue
            self._read_only = True
            return conn
        raise CacheFileError(
            f"cannot open the LLM response cache {self.path} read-only: {last}; the file or its "
            "folder is not writable and SQLite cannot read it as it is (a write-ahead log beside "
            "it may hold rows not yet in the file); copy the file (and its -wal and -shm files, "
            "if any) to a writable folder and point --llm-cache (LLMConfig.cache_path) at the copy"
        )

    @staticmethod
    def _setup(conn: sqlite3.Connection) -> None:
        conn.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
        # Switching to WAL needs a moment of exclusive access, which a busy peer can deny even
        # with the busy timeout set; the mode is stored in the file, so whoever wins sets it.
        deadline = time.monotonic() + BUSY_TIMEOUT_S
        while True:
            try:
                mode = conn.execute("PRAGMA journal_mode").fetchone()[0]
                if str(mode).lower() != "wal":
                    conn.execute("PRAGMA journal_mode = WAL")
                conn.execute(_SCHEMA)
                if conn.execute("PRAGMA user_version").fetchone()[0] == 0:
                    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
                break
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) or time.monotonic() > deadline:
                    raise
                time.sleep(0.01)
        _check_version(conn)

    def _error(self, what: str, exc: BaseException) -> CacheFileError:
        if isinstance(exc, PermissionError) or not os.access(self.path.parent, os.X_OK):
            return CacheFileError(
                f"{what} the LLM response cache {self.path}: {exc}; expected a folder this "
                "user may enter; fix the permissions of the file and the folders above it, or "
                "set --llm-cache (LLMConfig.cache_path) to a file you can read"
            )
        if "locked" in str(exc):
            return CacheFileError(
                f"{what} the LLM response cache {self.path}: {exc}; expected other processes "
                f"to release it within {BUSY_TIMEOUT_S:g} s; look for a hung process using it, "
                "and keep the file on a local disk (SQLite's WAL mode does not work over NFS)"
            )
        return CacheFileError(
            f"{what} the LLM response cache {self.path}: {exc}; expected an SQLite file written "
            "by twolip in a writable folder; delete the file (the replies in it are lost) or "
            "set LLMConfig.cache_path to another file"
        )

    def _connection(self) -> sqlite3.Connection:
        if self._conn is None:
            self._conn = self._open()
        return self._conn

    def get(self, key: str) -> CachedResponse | None:
        """The reply stored under ``key``, or None."""
        with self._lock:
            try:
                row = (
                    self._connection()
                    .execute(
                        "SELECT key, model, request, response, prompt_tokens, completion_tokens,"
                        " created FROM responses WHERE key = ?",
                        (key,),
                    )
                    .fetchone()
                )
            except sqlite3.Error as exc:
                raise self._error("cannot read", exc) from exc
        if row is None:
            return None
        try:
            text = row[3] if isinstance(row[3], str) else bytes(row[3]).decode(*_LONE_SURROGATES)
            return CachedResponse(
                key=row[0],
                model=row[1],
                request=json.loads(row[2]),
                text=text,
                prompt_tokens=int(row[4]),
                completion_tokens=int(row[5]),
                created=row[6],
            )
        except (TypeError, ValueError) as exc:  # a row edited or damaged by hand
            raise CacheFileError(
                f"the reply under key {key} in the LLM response cache {self.path} is damaged "
                f"({type(exc).__name__}: {exc}); expected a row written by twolip; delete that "
                f"row (sqlite3 {self.path} \"DELETE FROM responses WHERE key = '{key}'\") and "
                "the request is sent again"
            ) from exc

    def check_writable(self) -> None:
        """Refuse, before a paid request, a cache that could not keep its reply (a read-only
        file or folder): a row is written and rolled back, so nothing changes."""
        if self._writable:
            return
        with self._lock:
            conn = self._connection()
            try:
                conn.execute("BEGIN IMMEDIATE")
                try:
                    conn.execute(_INSERT, ("", "", "{}", "", 0, 0, ""))
                finally:
                    conn.execute("ROLLBACK")
            except sqlite3.Error as exc:
                if "locked" in str(exc):  # busy past the timeout, not read-only
                    raise self._error("cannot write", exc) from exc
                raise CacheFileError(
                    f"cannot write the LLM response cache {self.path}: {exc}; a reply would be "
                    "paid for and then lost, so no request was sent; make the file and its "
                    "folder writable, or copy the file to a writable folder and point "
                    "--llm-cache (LLMConfig.cache_path) at the copy (--offline reads a "
                    "read-only cache as it is)"
                ) from exc
            self._writable = True

    def _write_error(self, exc: sqlite3.Error) -> CacheFileError:
        if not self._read_only:
            return self._error("cannot write", exc)
        return CacheFileError(
            f"cannot write the LLM response cache {self.path}: it was opened read-only, since "
            f"the file or its folder is not writable ({exc}); make both writable, or copy the "
            "file to a writable folder and point --llm-cache (LLMConfig.cache_path) at the copy"
        )

    def put(
        self,
        key: str,
        request: dict[str, Any],
        text: str,
        prompt_tokens: int,
        completion_tokens: int,
    ) -> None:
        """Store a reply; a key already present keeps its first reply. A reply holding a lone
        surrogate (a JSON ``"\\ud800"`` from the server, not UTF-8) is kept exactly, as bytes,
        so that the feature it carries is refused by the source check, not the run ended."""
        request_text = json.dumps(request, sort_keys=True, ensure_ascii=False)
        if not _is_utf8(request_text):  # a re-prompt echoing such a reply: JSON escapes
            request_text = json.dumps(request, sort_keys=True)
        row = (
            key,
            str(request.get("model", "")),
            request_text,
            text if _is_utf8(text) else text.encode(*_LONE_SURROGATES),
            _sqlite_int(prompt_tokens),
            _sqlite_int(completion_tokens),
            datetime.now(UTC).isoformat(timespec="seconds"),
        )
        with self._lock:
            try:
                self._connection().execute(_INSERT, row)
            except sqlite3.Error as exc:
                raise self._write_error(exc) from exc

    def __len__(self) -> int:
        with self._lock:
            try:
                return int(
                    self._connection().execute("SELECT COUNT(*) FROM responses").fetchone()[0]
                )
            except sqlite3.Error as exc:
                raise self._error("cannot read", exc) from exc

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and self.get(key) is not None

    def close(self) -> None:
        """Close the file (idempotent); a later call reopens it."""
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

    def __enter__(self) -> ResponseCache:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ResponseCache({str(self.path)!r})"


_INSERT = (
    "INSERT INTO responses (key, model, request, response, prompt_tokens, completion_tokens,"
    " created) VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT (key) DO NOTHING"
)
"""A key already present keeps its first reply."""
_LONE_SURROGATES = ("utf-8", "surrogatepass")


def _check_version(conn: sqlite3.Connection) -> None:
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    if version != SCHEMA_VERSION:
        raise sqlite3.DatabaseError(
            f"schema version {version}, expected {SCHEMA_VERSION} (written by another "
            "twolip version)"
        )


def _is_utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _sqlite_int(value: int) -> int:
    """A count that fits SQLite's 64-bit integers (a server's absurd count is stored as 0)."""
    n = int(value)
    return n if 0 <= n < 2**63 else 0
