"""What every command shares: argument types, progress output, the LLM options."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from twolip.bounds import argparse_type
from twolip.llm.config import DEFAULT_MODEL, LLMConfig
from twolip.progress import Progress, log

MAX_CONCURRENT_HELP = (
    "at most N requests in flight to the endpoint across every process and worker sharing "
    "the cache folder (default: no limit)"
)


def check_strategies(names: list[str]) -> tuple[str, ...]:
    from twolip.induction.strategies import check_strategies as check

    return check(names)


def task(text: str) -> str:
    """A task name in any case (``chase`` is Chase); an unknown one is answered with the
    nearest registered names."""
    from twolip.errors import UnknownTaskError
    from twolip.games import resolve_task

    try:
        return resolve_task(text)
    except UnknownTaskError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def task_item(text: str) -> str:
    """A task of a list option (``--tasks``); ValueError for an unknown one."""
    try:
        return task(text)
    except argparse.ArgumentTypeError as exc:
        raise ValueError(str(exc)) from None


def distinct_tasks(names: list[str]) -> list[str]:
    from twolip.settings_checks import check_distinct

    return check_distinct("task", names)


def literal_limit(text: str) -> int | None:
    """``--pair-features-above``: a number of literals (0 or more), or ``none``."""
    if text.strip().lower() == "none":
        return None
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(
            f"expected a number of literals (0 or more) or 'none', got {text!r}"
        )
    return n


seed = argparse_type("seed")
"""A seed numpy accepts (:data:`twolip.bounds.BOUNDS`, as every door takes it)."""
gen_seed = argparse_type("gen_seed")
workers = argparse_type("workers")
"""Sandbox worker processes."""


def scale(text: str) -> tuple[float, float]:
    """``--scale LO,HI``: generated boards' longer side, in largest canonical sides."""
    from twolip.errors import InvalidSettingsError
    from twolip.games import parse_scale

    try:
        return parse_scale(text)
    except InvalidSettingsError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


SCALE_HELP = (
    "generate boards whose longer side is LO to HI times the largest canonical instance's "
    "(e.g. 1,2: larger than every canonical board, up to twice the size)"
)


def out_path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


def seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 10**7:
        raise argparse.ArgumentTypeError(f"expected seconds > 0, got {text!r}")
    return value


class Reporter:
    """Progress messages through the ``twolip`` logger (``--quiet`` shows warnings only)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet

    def __call__(self, msg: str) -> None:
        log.info(msg)

    def warn(self, msg: str) -> None:
        log.warning(msg)

    def bar(self, total: int, desc: str, interval: float = 5.0) -> Progress:
        return Progress(total, desc, interval=interval, enabled=not self.quiet)


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Help that says each option's default, as argparse's ``ArgumentDefaultsHelpFormatter``
    does, but not where the help already says it or where there is none to say (a flag, an
    option that is off unless given)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            not action.option_strings
            or "default" in text.lower()
            or default is None
            or default is False
            or default is argparse.SUPPRESS
        ):
            return action.help
        if isinstance(default, list | tuple):
            shown = ",".join(str(v) for v in default)
        else:
            shown = str(default)
        return f"{text} (default: {shown.replace('%', '%%')})".lstrip()


def add_verbosity_options(p: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` (warnings only) and ``-v/--verbose`` (debug), on every command."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="no progress output, warnings only")
    g.add_argument("-v", "--verbose", action="store_true", help="debug messages too")


def add_llm_options(p: argparse.ArgumentParser, title: str, *, budget: bool) -> None:
    """The LLM options of ``learn``/``run`` and of the sweeps, defined once."""
    llm = p.add_argument_group(title)
    llm.add_argument("--base-url", help="endpoint, e.g. http://localhost:8000/v1 (vLLM, Ollama...)")
    llm.add_argument(
        "--model", help=f"model name (default {DEFAULT_MODEL} once an LLM is configured)"
    )
    llm.add_argument("--api-key-env", default="OPENAI_API_KEY", help="variable holding the key")
    llm.add_argument("--llm-cache", type=Path, help="SQLite response cache (default: user cache)")
    llm.add_argument("--offline", action="store_true", help="answer only from the LLM cache")
    if budget:
        llm.add_argument(
            "--max-requests", type=argparse_type("max_requests"), help="budget of real LLM requests"
        )
    # learn/run fill in LLMConfig's defaults; a sweep passes only what was given (unit options)
    defaults = LLMConfig()
    llm.add_argument(
        "--llm-timeout",
        type=seconds,
        default=defaults.timeout_s if budget else None,
        help=f"seconds one reply may take, whole (default {defaults.timeout_s:g})",
    )
    llm.add_argument(
        "--llm-total-timeout",
        type=seconds,
        default=defaults.total_timeout_s if budget else None,
        help="seconds all LLM requests of the run (a sweep: of one unit) may take together "
        f"(default {defaults.total_timeout_s:g})",
    )
    llm.add_argument(
        "--llm-retries",
        type=argparse_type("llm_retries"),
        default=defaults.max_retries if budget else None,
        help=f"retries of a failed request (default {defaults.max_retries})",
    )
    llm.add_argument(
        "--max-concurrent", type=argparse_type("max_concurrent"), help=MAX_CONCURRENT_HELP
    )


def llm_configured(args: argparse.Namespace) -> bool:
    return bool(args.base_url or args.model or args.offline)


def llm_options(args: argparse.Namespace) -> dict[str, Any]:
    """Unit options naming the LLM (the key stays in the environment)."""
    if not llm_configured(args):
        return {}
    opts: dict[str, Any] = {
        "llm_model": args.model or DEFAULT_MODEL,
        "llm_api_key_env": args.api_key_env,
    }
    if args.base_url:
        opts["llm_base_url"] = args.base_url
    if args.llm_cache:
        opts["llm_cache"] = str(args.llm_cache.resolve())
    if args.offline:
        opts["llm_offline"] = True
    if args.max_concurrent:
        opts["llm_max_concurrent"] = args.max_concurrent
    for flag, option in (
        ("llm_timeout", "llm_timeout_s"),
        ("llm_total_timeout", "llm_total_timeout_s"),
        ("llm_retries", "llm_retries"),
    ):
        if getattr(args, flag, None) is not None:
            opts[option] = getattr(args, flag)
    return opts
