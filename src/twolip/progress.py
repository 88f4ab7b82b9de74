"""Logging and progress a person can follow, on a terminal or in a log file.

Library code reports through the one ``twolip`` logger (``logging.getLogger("twolip")``), so
the caller chooses what to see; the command line maps ``--quiet``/``--verbose`` onto it with
:func:`configure_logging`. :class:`Progress` counts long work (sweep units, evaluated
instances): on a terminal a tqdm bar that stays on screen when it ends, elsewhere (nohup, CI, a
pipe) log lines with done/total, failures, elapsed time and ETA, at most one every
``interval`` seconds, plus the last one.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import IO, Any

log = logging.getLogger("twolip")

QUIET, NORMAL, VERBOSE = -1, 0, 1


class _CliFormatter(logging.Formatter):
    """Plain messages for information, ``twolip: warning:`` and the like above it."""

    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        if record.exc_info and record.levelno >= logging.ERROR:
            msg += "\n" + self.formatException(record.exc_info)
        if record.levelno >= logging.WARNING:
            return f"twolip: {record.levelname.lower()}: {msg}"
        if record.levelno <= logging.DEBUG:
            return f"[{record.name}] {msg}"
        return msg


_HANDLER_MARK = "_twolip_cli_handler"


def configure_logging(verbosity: int = NORMAL, stream: IO[str] | None = None) -> None:
    """Send the ``twolip`` logger to ``stream`` (stderr): warnings only when quiet, debug when
    verbose. Calling it again replaces the handler it added before (tests call ``main`` often)."""
    level = {QUIET: logging.WARNING, NORMAL: logging.INFO}.get(verbosity, logging.DEBUG)
    for handler in list(log.handlers):
        if getattr(handler, _HANDLER_MARK, False):
            log.removeHandler(handler)
    handler = logging.StreamHandler(stream if stream is not None else sys.stderr)
    setattr(handler, _HANDLER_MARK, True)
    handler.setFormatter(_CliFormatter())
    log.addHandler(handler)
    log.setLevel(level)


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class Progress:
    """done/total of long work; a bar on a terminal, log lines elsewhere.

    ``update(failed=True)`` counts a failure too. ``interval`` is the least time between two
    log lines (0: one per update); the line of the last update is always written. ``enabled``
    False shows nothing (``--quiet``). ``tty`` overrides the terminal check (tests).
    """

    def __init__(
        self,
        total: int,
        desc: str,
        *,
        interval: float = 10.0,
        enabled: bool = True,
        stream: IO[str] | None = None,
        tty: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
        logger: logging.Logger = log,
    ) -> None:
        self.total = total
        self.desc = desc
        self.interval = interval
        self.done = 0
        self.failed = 0
        self._clock = clock
        self._start = clock()
        self._last_line = -float("inf")
        self._logger = logger
        self._enabled = enabled and total > 0
        out = stream if stream is not None else sys.stderr
        on_tty = tty if tty is not None else bool(getattr(out, "isatty", lambda: False)())
        self._bar: Any = None
        if self._enabled and on_tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, file=out, leave=True, dynamic_ncols=True)

    def line(self) -> str:
        """``desc: done/total done, F failed, elapsed, ETA``."""
        elapsed = self._clock() - self._start
        text = f"{self.desc}: {self.done}/{self.total} done"
        if self.failed:
            text += f", {self.failed} failed"
        text += f", {_duration(elapsed)} elapsed"
        if 0 < self.done < self.total:
            text += f", ETA {_duration(elapsed / self.done * (self.total - self.done))}"
        return text

    def update(self, n: int = 1, failed: bool = False) -> None:
        self.done += n
        if failed:
            self.failed += n
        if not self._enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            return
        now = self._clock()
        if self.done >= self.total or now - self._last_line >= self.interval:
            self._last_line = now
            self._logger.info(self.line())

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
