"""What every command shares: argument types, progress output, the LLM options."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from twolip.llm.config import DEFAULT_MODEL


def parse_ids(text: str) -> list[int]:
    try:
        ids = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated instance numbers such as 0,1,2; got {text!r}"
        ) from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one instance number")
    return ids


def parse_strategies(text: str) -> tuple[str, ...]:
    from twolip.induction.strategies import check_strategies

    try:
        return check_strategies([part.strip() for part in text.split(",") if part.strip()])
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (comma-separated)") from None


def positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {n}")
    return n


class Reporter:
    """Progress messages on stderr unless ``--quiet``."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet

    def __call__(self, msg: str) -> None:
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def bar(self, total: int, desc: str) -> Any:
        from tqdm import tqdm

        return tqdm(
            total=total,
            desc=desc,
            disable=True if self.quiet else None,
            file=sys.stderr,
            leave=False,
        )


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
    return opts
