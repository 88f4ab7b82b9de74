"""How to reach an LLM and what a call cost: the configuration, the usage counts, the reply.

Kept apart from the client so the CLI and the experiment units can describe an LLM (and record
it) without the SDK or the network.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from twolip.errors import LLMConfigError

DEFAULT_MODEL = "gpt-4.1"
"""The paper's model; every default that names a model uses this one."""
OPENAI_BASE_URL = "https://api.openai.com/v1"


def url_problem(url: Any) -> str | None:
    """Why ``url`` cannot be an endpoint's base URL (None when it can): checked before any
    request, since the SDK would raise an untyped error, or retry a URL that can never work."""
    example = "e.g. http://localhost:8000/v1 or https://api.openai.com/v1"
    if not isinstance(url, str) or not url.strip() or url != url.strip() or "\n" in url:
        return f"must be a URL without surrounding blanks, got {url!r}; {example}"
    try:
        parts = urlsplit(url)
        parts.port  # noqa: B018 - parses the port, raising ValueError on a bad one
    except ValueError as exc:
        return f"is not a valid URL ({exc}), got {url!r}; {example}"
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return f"must start with http:// or https:// and name a host, got {url!r}; {example}"
    return None


def default_cache_path() -> Path:
    """``llm-cache.sqlite`` in the user's cache folder for twolip (platformdirs: on Linux
    ``$XDG_CACHE_HOME/twolip``, else ``~/.cache/twolip``; ``~/Library/Caches/twolip`` on macOS),
    or a cache already in ``~/.cache/twolip`` (``$XDG_CACHE_HOME/twolip``) where that folder is
    not the platform's, so that no cached reply is lost."""
    import platformdirs

    path = platformdirs.user_cache_path("twolip") / "llm-cache.sqlite"
    xdg = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    plain = xdg / "twolip" / "llm-cache.sqlite"
    return plain if plain != path and plain.exists() and not path.exists() else path


@dataclass(frozen=True)
class LLMConfig:
    """How to reach the model and how to sample from it.

    ``base_url`` None means the SDK default: ``$OPENAI_BASE_URL`` or OpenAI. ``api_key_env`` names
    the environment variable that holds the key (local servers take any non-empty value, e.g.
    ``OPENAI_API_KEY=local``). ``max_retries`` retries follow 429, 408/409, 5xx, dropped
    connections and timeouts, waiting ``backoff_s * 2**i`` with jitter (or a short Retry-After).
    ``timeout_s`` is the wall-clock limit of one attempt, whole reply included (a server that
    trickles bytes cannot stretch it); ``total_timeout_s`` bounds all the requests and waits of
    the client's life (None: no bound); the command line sets them with ``--llm-timeout``,
    ``--llm-total-timeout`` and ``--llm-retries``.
    ``max_response_bytes`` caps the body of one reply (a fast server could otherwise send
    gigabytes within the timeout; see :mod:`twolip.llm.capped`).
    ``max_requests`` caps the requests sent to the server (cache hits are free; the retries of
    one request count once). ``cache_path`` None means :func:`default_cache_path`.
    ``max_concurrent`` caps the requests in flight to this endpoint across every process that
    shares ``slots_dir`` (default: ``llm-slots`` beside the cache; see
    :mod:`twolip.llm.endpoint_limit`); None: no shared limit.
    """

    model: str = DEFAULT_MODEL
    base_url: str | None = None
    api_key_env: str = "OPENAI_API_KEY"
    temperature: float = 0.0
    top_p: float = 1.0
    seed: int | None = 0
    max_tokens: int = 4096
    timeout_s: float = 120.0
    total_timeout_s: float | None = 7200.0
    max_response_bytes: int = 16 * 2**20
    max_retries: int = 4
    backoff_s: float = 1.0
    cache_path: Path | None = None
    offline: bool = False
    max_requests: int | None = None
    max_concurrent: int | None = None
    slots_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.cache_path is not None and not isinstance(self.cache_path, Path):
            object.__setattr__(self, "cache_path", Path(self.cache_path))
        problems = []
        if not isinstance(self.model, str) or not self.model.strip():
            problems.append(f"model must be a non-empty model name, got {self.model!r}")
        if not isinstance(self.api_key_env, str) or not self.api_key_env.strip():
            problems.append(
                f"api_key_env must name an environment variable, got {self.api_key_env!r}"
            )
        if not 0.0 <= self.temperature <= 2.0:
            problems.append(f"temperature must be in [0, 2], got {self.temperature}")
        if not 0.0 < self.top_p <= 1.0:
            problems.append(f"top_p must be in (0, 1], got {self.top_p}")
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int)
        ):
            problems.append(f"seed must be an int or None, got {self.seed!r}")
        if self.max_tokens < 1:
            problems.append(f"max_tokens must be >= 1, got {self.max_tokens}")
        if not self.timeout_s > 0:
            problems.append(f"timeout_s must be > 0, got {self.timeout_s}")
        if self.total_timeout_s is not None and not self.total_timeout_s > 0:
            problems.append(f"total_timeout_s must be > 0 or None, got {self.total_timeout_s}")
        if (
            isinstance(self.max_response_bytes, bool)
            or not isinstance(self.max_response_bytes, int)
            or self.max_response_bytes < 1024
        ):
            problems.append(
                f"max_response_bytes must be an integer >= 1024, got {self.max_response_bytes!r}"
            )
        if self.max_retries < 0:
            problems.append(f"max_retries must be >= 0, got {self.max_retries}")
        if not self.backoff_s >= 0:
            problems.append(f"backoff_s must be >= 0, got {self.backoff_s}")
        if self.max_requests is not None and self.max_requests < 0:
            problems.append(f"max_requests must be >= 0 or None, got {self.max_requests}")
        if self.max_concurrent is not None and (
            isinstance(self.max_concurrent, bool)
            or not isinstance(self.max_concurrent, int)
            or self.max_concurrent < 1
        ):
            problems.append(
                f"--max-concurrent (max_concurrent) must be a positive integer or None, "
                f"got {self.max_concurrent!r}"
            )
        if self.base_url is not None:
            problem = url_problem(self.base_url)
            if problem:
                problems.append(f"--base-url (base_url) {problem}")
        if problems:
            raise LLMConfigError("invalid LLMConfig: " + "; ".join(problems))

    def resolved_base_url(self) -> str:
        """The URL requests go to, as the SDK resolves it."""
        return (self.base_url or os.environ.get("OPENAI_BASE_URL") or OPENAI_BASE_URL).rstrip("/")

    def resolved_cache_path(self) -> Path:
        return self.cache_path if self.cache_path is not None else default_cache_path()


@dataclass
class Usage:
    """What a client spent. ``requests`` are successful HTTP calls, ``failures`` failed attempts
    (each retry counts), tokens are those the server reported for real requests only."""

    requests: int = 0
    cache_hits: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    failures: int = 0

    def to_json(self) -> dict[str, int]:
        return asdict(self)

    def add(self, other: Usage) -> None:
        """Add ``other``'s counts to these (e.g. to total several clients)."""
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))


@dataclass(frozen=True)
class LLMReply:
    """A reply's text; the token counts are the original request's, also for cache hits."""

    text: str
    cached: bool
    prompt_tokens: int
    completion_tokens: int
    key: str
