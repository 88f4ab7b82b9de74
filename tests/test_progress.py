"""Progress a person can follow: log lines off a terminal, a bar that stays on one, verbosity."""

from __future__ import annotations

import io
import logging

import pytest

from twolip.progress import NORMAL, QUIET, VERBOSE, Progress, configure_logging


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _logger(stream: io.StringIO) -> logging.Logger:
    logger = logging.getLogger("twolip.test-progress")
    logger.handlers = [logging.StreamHandler(stream)]
    logger.setLevel(logging.INFO)
    logger.propagate = False
    return logger


def test_lines_off_a_terminal_say_done_failed_elapsed_and_eta() -> None:
    stream, clock = io.StringIO(), Clock()
    with Progress(4, "units", interval=0.0, tty=False, clock=clock, logger=_logger(stream)) as p:
        clock.now = 10.0
        p.update()
        clock.now = 20.0
        p.update(failed=True)
        clock.now = 95.0
        p.update()
        p.update()
    lines = stream.getvalue().splitlines()
    assert lines == [
        "units: 1/4 done, 10 s elapsed, ETA 30 s",
        "units: 2/4 done, 1 failed, 20 s elapsed, ETA 20 s",
        "units: 3/4 done, 1 failed, 1 min 35 s elapsed, ETA 32 s",
        "units: 4/4 done, 1 failed, 1 min 35 s elapsed",
    ]


def test_interval_limits_lines_but_the_last_is_always_written() -> None:
    stream, clock = io.StringIO(), Clock()
    p = Progress(100, "evaluating", interval=30.0, tty=False, clock=clock, logger=_logger(stream))
    for i in range(100):
        clock.now = float(i + 1)  # one instance a second: lines at 1, 31, 61, 91 s and the last
        p.update()
    lines = stream.getvalue().splitlines()
    assert [line.split(" done")[0] for line in lines] == [
        f"evaluating: {n}/100" for n in (1, 31, 61, 91, 100)
    ]


def test_disabled_progress_writes_nothing_but_still_counts() -> None:
    stream = io.StringIO()
    p = Progress(3, "units", interval=0.0, tty=False, enabled=False, logger=_logger(stream))
    p.update()
    p.update(failed=True)
    assert stream.getvalue() == ""
    assert (p.done, p.failed) == (2, 1)


def test_the_bar_on_a_terminal_stays_on_screen() -> None:
    stream = io.StringIO()
    with Progress(5, "units", stream=stream, tty=True) as p:
        for _ in range(5):
            p.update()
    out = stream.getvalue()
    # leave=True: the final state is the last thing on the line, not cleared away
    assert "5/5" in out.split("\r")[-1]
    assert out.endswith("\n")


@pytest.mark.parametrize(
    ("verbosity", "shown"),
    [(QUIET, {"warning"}), (NORMAL, {"info", "warning"}), (VERBOSE, {"debug", "info", "warning"})],
)
def test_quiet_and_verbose_map_onto_the_twolip_logger(verbosity: int, shown: set[str]) -> None:
    stream = io.StringIO()
    configure_logging(verbosity, stream)
    try:
        child = logging.getLogger("twolip.pipeline")
        child.debug("debug")
        child.info("info")
        child.warning("warning")
        out = stream.getvalue()
        assert {w for w in ("debug", "info", "warning") if w in out} == shown
        if "warning" in shown:
            assert "twolip: warning: warning" in out
    finally:
        configure_logging(NORMAL)
