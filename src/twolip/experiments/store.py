"""The SQLite store of a sweep: one row per finished unit, and leases that share the work.

Several sweeps (or machines sharing a folder) may write one ``results.sqlite``: before running a
unit a sweep *claims* it (a row in ``claims`` with an expiry, renewed while the unit runs), so
concurrent runs split the units instead of each running all of them; a claim whose owner died
expires and the unit is taken over. A file it refuses is never written to: it is checked
read-only first (its header, its integrity, its tables and their columns; an empty file is
refused too), and the error says what is wrong and how to recover. A new database is created
whole, and reading a store that has no file yet creates nothing. Every row's key is checked
against the unit its record names, so no unit counts as finished by another's record.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import time
import uuid
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twolip import safe_io
from twolip.errors import ENVIRONMENT_ERRORS, ResultStoreError
from twolip.experiments.method_names import canonical_method

if TYPE_CHECKING:
    from twolip.experiments.unit import Unit

SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY,
    task TEXT, method TEXT, num_demos INTEGER, seed INTEGER,
    record TEXT NOT NULL,
    finished_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS claims (
    key TEXT PRIMARY KEY,
    owner TEXT NOT NULL,
    expires REAL NOT NULL
);
"""
LEASE_SECONDS = 900.0
"""How long a claim holds without renewal; a sweep renews its claims every minute or so."""
LOCK_WAIT_SECONDS = 60.0
"""How long a call waits for another sweep's write to the file before it gives up."""
_MAGIC = b"SQLite format 3\x00"
COLUMNS = {
    "results": ("key", "task", "method", "num_demos", "seed", "record", "finished_at"),
    "claims": ("key", "owner", "expires"),
}
"""The tables of a results database and their columns, in order (:data:`SCHEMA`)."""


def new_owner() -> str:
    """A name for one sweep process, unique across machines sharing the folder."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


def owner_alive(owner: str) -> bool:
    """False only when ``owner`` is a sweep of this machine whose process is gone (killed): its
    claims are then void at once instead of after their lease. Other machines' sweeps are
    assumed alive until their lease expires."""
    host, _, rest = owner.partition(":")
    pid_text = rest.partition(":")[0]
    if host != socket.gethostname() or not pid_text.isdigit():
        return True
    try:
        os.kill(int(pid_text), 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. no permission to signal it: it exists
        return True
    return True


_ENVIRONMENT_ERROR_NAMES = frozenset(error.__name__ for error in ENVIRONMENT_ERRORS)


class ResultStore:
    """One row per finished unit; safe to open from several processes."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._checked = False
        self._prepared = False
        self._rows_checked: set[tuple[str, int]] = set()

    # ------------------------------------------------------------------ opening
    def _damaged(self, what: str) -> ResultStoreError:
        return ResultStoreError(
            f"{self.path}: {what}; the file was left untouched. To recover, move it aside "
            f"(mv {self.path} {self.path}.damaged) and rerun the same command: every unit is "
            "then run again (or restore the file from a backup, or try "
            f"`sqlite3 {self.path} .recover` to save what it still holds)"
        )

    def _check_existing(self) -> None:
        """Refuse a damaged file before anything could write to it (checked read-only)."""
        if self._checked or not self.path.exists():
            return
        if not self.path.is_file():
            raise ResultStoreError(f"{self.path}: not a regular file; expected a results database")
        with self.path.open("rb") as fh:
            head = fh.read(len(_MAGIC))
        if not head:  # twolip creates its database whole: an empty file is not one of its own
            raise self._damaged("an empty file (0 bytes), not a results database")
        if head != _MAGIC:
            raise self._damaged("not an SQLite database (its first bytes are not an SQLite header)")
        try:
            con = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True)
            try:
                verdict = con.execute("PRAGMA quick_check").fetchone()[0]
                tables = {
                    name: tuple(col[1] for col in con.execute(f"PRAGMA table_info('{name}')"))
                    for (name,) in con.execute(
                        "SELECT name FROM sqlite_master WHERE type = 'table' "
                        "AND name NOT LIKE 'sqlite_%'"
                    )
                }
            finally:
                con.close()
        except sqlite3.DatabaseError as exc:
            raise self._damaged(f"a damaged SQLite database ({exc})") from None
        if verdict != "ok":
            raise self._damaged(f"a damaged SQLite database (integrity check: {verdict})")
        self._check_schema(tables)
        self._checked = True

    def _check_schema(self, tables: dict[str, tuple[str, ...]]) -> None:
        """An SQLite file of other tables, or whose tables lack columns, is another program's
        (or a damaged) database: refused before anything (tables, journal mode) is changed."""
        if not tables:
            return  # a database with nothing in it yet: made a results database
        other = sorted(set(tables) - set(COLUMNS))
        if other or "results" not in tables:
            found = ", ".join(sorted(tables))
            raise self._damaged(
                f"an SQLite database of other tables ({found}), not a results database (tables "
                f"{' and '.join(COLUMNS)})"
            )
        for name, columns in tables.items():
            if columns != COLUMNS[name]:
                raise self._damaged(
                    f"a results database whose table {name} has the columns "
                    f"({', '.join(columns)}), expected ({', '.join(COLUMNS[name])})"
                )

    def _create(self) -> None:
        """A new database, set up in a temporary file beside it and linked into place whole,
        so no one ever sees it empty (and refuses it) or half made; another sweep creating it
        at the same moment wins, and its file is used."""
        import tempfile

        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=self.path.parent)
        os.close(fd)
        try:
            con = sqlite3.connect(tmp)
            try:
                con.execute("PRAGMA journal_mode=WAL")
                con.executescript(SCHEMA)
                con.commit()
            finally:
                con.close()
            try:
                os.link(tmp, self.path)
            except FileExistsError:
                pass
            except OSError:  # a file system without hard links
                if not self.path.exists():
                    os.replace(tmp, self.path)
        except sqlite3.Error as exc:
            raise ResultStoreError(
                f"{self.path}: cannot create the results database ({exc})"
            ) from None
        finally:
            with suppress(OSError):
                os.unlink(tmp)

    def _open(self) -> sqlite3.Connection:
        try:
            return sqlite3.connect(self.path, timeout=LOCK_WAIT_SECONDS)
        except sqlite3.Error as exc:
            raise ResultStoreError(
                f"{self.path}: cannot open the results database ({exc})"
            ) from None

    def _locked(self, exc: sqlite3.OperationalError) -> ResultStoreError:
        return ResultStoreError(
            f"{self.path}: the results database stayed locked for {LOCK_WAIT_SECONDS:.0f} s "
            f"({exc}); look for a hung sweep using it, and keep it on a local disk (not NFS)"
        )

    def _prepare(self) -> None:
        """Switch the file to WAL and create the tables, once per store. Switching a new file's
        journal needs it alone, and SQLite answers a second sweep doing the same at that moment
        with "locked" at once instead of waiting, so this step retries until the wait is up."""
        if self._prepared:
            return
        deadline = time.monotonic() + LOCK_WAIT_SECONDS
        pause = 0.01
        while True:
            con = self._open()
            try:
                con.execute("PRAGMA journal_mode=WAL")
                con.executescript(SCHEMA)
                con.commit()
                break
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) and "busy" not in str(exc):
                    raise self._damaged(f"a damaged SQLite database ({exc})") from None
                if time.monotonic() > deadline:
                    raise self._locked(exc) from None
            except sqlite3.DatabaseError as exc:
                raise self._damaged(f"a damaged SQLite database ({exc})") from None
            finally:
                con.close()
            time.sleep(pause)
            pause = min(0.5, pause * 2)
        self._prepared = True

    @contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        safe_io.ensure_dir(self.path.parent, "results")
        if not self.path.exists():
            self._create()
        self._check_existing()
        if not self.path.exists():  # moved aside since: set the new file up again
            self._prepared = False
        self._prepare()
        con = self._open()
        try:
            yield con
            con.commit()
        except sqlite3.DatabaseError as exc:
            if isinstance(exc, sqlite3.OperationalError) and "locked" in str(exc):
                raise self._locked(exc) from None
            raise self._damaged(f"a damaged SQLite database ({exc})") from None
        finally:
            con.close()

    # ------------------------------------------------------------------ results
    def done(self, *, retry_errors: bool = False) -> set[str]:
        """Keys of finished units; with ``retry_errors``, units whose method failed are not
        counted as finished (so a rerun tries them again). A store with no file yet has none
        (and reading it creates nothing); every row's key is checked against its record."""
        rows = self._rows("SELECT key, record FROM results")
        return {key for key, text in rows if self._finished(key, text, retry_errors)}

    def _rows(self, query: str) -> list[tuple[str, Any]]:
        """The (key, record text) rows of ``query``, each checked (:meth:`check_rows`)."""
        if not self.path.exists():
            return []
        with self._connect() as con:
            rows = list(con.execute(query))
        self._check_rows(rows)
        return rows

    def check_rows(self) -> None:
        """Refuse a store with a row whose key is not the key of the unit its record was made
        by: that unit would count as finished without its record showing in any table, and
        the record's own unit would be run and counted again."""
        self._rows("SELECT key, record FROM results")

    def _check_rows(self, rows: list[tuple[str, Any]]) -> None:
        from twolip.experiments.unit import stored_key

        bad = []
        for key, text in rows:
            seen = (str(key), hash(text))
            if seen in self._rows_checked:
                continue
            record = self._record(key, text)
            try:
                theirs = stored_key(record)
                why = f"it is the record of another unit, {theirs[:200]}"
            except KeyError as exc:
                theirs, why = "", f"it has no field {exc}"
            if theirs == key:
                self._rows_checked.add(seen)
            else:
                bad.append(f"{str(key)[:200]} ({why})")
        if bad:
            raise ResultStoreError(
                f"{self.path}: {len(bad)} stored record(s) cannot be read as the record of "
                f"their unit, so those units would count as finished but show in no table: "
                f"{'; '.join(bad[:3])}{'; ...' if len(bad) > 3 else ''}; expected records "
                f'written by twolip; delete those rows (sqlite3 {self.path} "DELETE FROM '
                "results WHERE key = '...'\") and rerun the same command to run them again"
            )

    def put(self, unit: Unit, record: dict[str, Any]) -> None:
        with self._connect() as con:
            con.execute(
                "INSERT OR REPLACE INTO results VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    unit.key,
                    unit.task,
                    unit.method,
                    unit.num_demos,
                    unit.seed,
                    json.dumps(safe_io.finite(record), default=str, allow_nan=False),
                    time.time(),
                ),
            )

    def records(self) -> list[dict[str, Any]]:
        return [record for _, record in self.keyed_records()]

    def keyed_records(self) -> list[tuple[str, dict[str, Any]]]:
        """Every stored record with the key of the unit it was stored for."""
        rows = self._rows("SELECT key, record FROM results ORDER BY task, method, num_demos, seed")
        return [(key, self._record(key, text)) for key, text in rows]

    def _finished(self, key: str, text: Any, retry_errors: bool) -> bool:
        """Whether a stored record ends its unit: a result does, and so does an error of the
        method unless ``retry_errors``; an environment error (a missing key, a lost server),
        which earlier versions recorded, never does, since it says nothing of the method."""
        record = self._record(key, text)
        if record.get("status") != "error":
            return True
        error = record.get("error")
        name = error.split(":", 1)[0] if isinstance(error, str) else ""
        return not retry_errors and name not in _ENVIRONMENT_ERROR_NAMES

    def _record(self, key: str, text: Any) -> dict[str, Any]:
        where = f"{self.path}: the record of unit {str(key)[:200]}"
        if not isinstance(text, str):
            raise ResultStoreError(f"{where} is not text; delete that row or the file to rerun it")
        data = safe_io.loads(text, ResultStoreError, where)
        if not isinstance(data, dict):
            raise ResultStoreError(
                f"{where} is a JSON {type(data).__name__}, expected an object; delete that row "
                f"(sqlite3 {self.path} \"DELETE FROM results WHERE key = '...'\") to rerun it"
            )
        if isinstance(data.get("method"), str):  # a record that names its method by an alias
            data["method"] = canonical_method(data["method"])
        return data

    # ------------------------------------------------------------------ claims
    def claim(
        self,
        key: str,
        owner: str,
        *,
        retry_errors: bool = False,
        lease_s: float = LEASE_SECONDS,
    ) -> bool:
        """Take the unit ``key`` for ``owner`` unless it is finished (an error record counts as
        finished unless ``retry_errors``) or another owner holds an unexpired claim on it; True
        when ``owner`` now holds it."""
        now = time.time()
        with self._connect() as con:
            con.execute("BEGIN IMMEDIATE")  # one claimer at a time
            row = con.execute("SELECT record FROM results WHERE key = ?", (key,)).fetchone()
            if row is not None and self._finished(key, row[0], retry_errors):
                return False
            held = con.execute("SELECT owner, expires FROM claims WHERE key = ?", (key,)).fetchone()
            if held is not None and held[0] != owner and held[1] > now and owner_alive(held[0]):
                return False
            con.execute(
                "INSERT OR REPLACE INTO claims VALUES (?, ?, ?)", (key, owner, now + lease_s)
            )
            return True

    def renew(self, keys: Iterable[str], owner: str, lease_s: float = LEASE_SECONDS) -> None:
        """Extend ``owner``'s claims on ``keys`` (while their units run)."""
        expires = time.time() + lease_s
        with self._connect() as con:
            con.executemany(
                "UPDATE claims SET expires = ? WHERE key = ? AND owner = ?",
                [(expires, k, owner) for k in keys],
            )

    def holders(self, keys: Iterable[str]) -> dict[str, tuple[str, float]]:
        """The live claims on ``keys``: key -> (owner, expiry time)."""
        wanted = set(keys)
        if not self.path.exists():
            return {}
        with self._connect() as con:
            rows = list(con.execute("SELECT key, owner, expires FROM claims"))
        now = time.time()
        return {k: (o, e) for k, o, e in rows if k in wanted and e > now and owner_alive(str(o))}

    def release(self, key: str, owner: str) -> None:
        with self._connect() as con:
            con.execute("DELETE FROM claims WHERE key = ? AND owner = ?", (key, owner))
