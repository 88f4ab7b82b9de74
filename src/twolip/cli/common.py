"""What every command shares: argument types, progress output, the LLM options."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from twolip.llm.config import DEFAULT_MODEL
from twolip.progress import Progress, log

MAX_CONCURRENT_HELP = (
    "at most N requests in flight to the endpoint across every process and worker sharing "
    "the cache folder (default: no limit)"
)


def check_strategies(names: list[str]) -> tuple[str, ...]:
    from twolip.induction.strategies import check_strategies as check

    return check(names)


def positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {n}")
    return n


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
        llm.add_argument("--max-requests", type=positive, help="budget of real LLM requests")
    llm.add_argument("--max-concurrent", type=positive, help=MAX_CONCURRENT_HELP)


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
    return opts
