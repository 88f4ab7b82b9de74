"""Typed errors. Each message states what was expected, what came, and how to fix it."""

from __future__ import annotations


class TwolipError(Exception):
    """Base class of every error twolip raises on purpose (the CLI turns these into exit 2)."""


class UnknownTaskError(TwolipError, KeyError):
    """A task name that is not registered; the message suggests the nearest names."""

    def __init__(self, name: str, known: tuple[str, ...]) -> None:
        self.name = name
        self.known = known
        import difflib

        near = difflib.get_close_matches(str(name).lower(), [k.lower() for k in known], n=3)
        by_lower = {k.lower(): k for k in known}
        hint = f"did you mean {' or '.join(repr(by_lower[n]) for n in near)}? " if near else ""
        super().__init__(
            f"unknown task {name!r}: {hint}expected one of {', '.join(known)} (a game of your "
            "own is registered with twolip.games.register or an entry point of the group "
            "'twolip.games')"
        )

    def __str__(self) -> str:  # KeyError would otherwise quote the whole message
        return str(self.args[0])

    def __reduce__(self) -> tuple[type[UnknownTaskError], tuple[str, tuple[str, ...]]]:
        """Pickled by its constructor's arguments: a worker process raising it must not break
        the process pool (the default would call ``__init__`` with the message alone)."""
        return (type(self), (self.name, self.known))


class RegistrationError(TwolipError, ValueError):
    """A game that cannot be registered or loaded: a bad name or target, a name taken, a
    class that is no :class:`~twolip.games.Game`, a package whose game fails to import."""


class GameContractError(TwolipError, AssertionError):
    """A game breaks a property of the game contract (:func:`twolip.games.check_game`);
    ``check`` names the property."""

    def __init__(self, check: str, message: str) -> None:
        self.check = check
        super().__init__(message)

    def __reduce__(self) -> tuple[type[GameContractError], tuple[str, str]]:
        return (type(self), (self.check, str(self.args[0])))


class EpisodeFileError(TwolipError, ValueError):
    """A demonstrations file that does not parse or does not replay (the message names the
    file, the episode and the step)."""


class InvalidSettingsError(TwolipError, ValueError):
    """A setting or argument outside what is accepted (a count below 1, an unknown name...)."""


class UsageError(TwolipError):
    """A command-line usage problem found after parsing (the CLI's own checks)."""


class InvalidGridError(TwolipError, ValueError):
    """A grid that is not a valid state of its task (bad token, ragged rows, missing pieces...)."""


class InvalidActionError(TwolipError, ValueError):
    """An action that is not a click on a cell of the grid."""


class UnsupportedStateError(TwolipError, RuntimeError):
    """A state where the original implementation crashes; we refuse it with a clear message."""


class ExpertError(TwolipError, RuntimeError):
    """The task's expert cannot act in this state (the original would crash or misbehave)."""


class GenerationError(TwolipError, RuntimeError):
    """The generator found no layout the expert solves within its draws (a board size range
    too small or too narrow for the task)."""


class InstanceFileError(TwolipError, ValueError):
    """A broken instance file; the message names the file, the instance and the problem."""


class FeatureFileError(TwolipError, ValueError):
    """A broken feature library file."""


class ModelFileError(TwolipError, ValueError):
    """A broken learned-model file."""


class SandboxError(TwolipError, RuntimeError):
    """The sandbox itself cannot run (a worker fails to start, or it is used after close)."""


class TranscriptError(TwolipError, OSError):
    """The transcript folder cannot be written."""


class CacheFileError(TwolipError, OSError):
    """The cache file cannot be opened, read or written (not a database, no permission...)."""


class CaPError(TwolipError, RuntimeError):
    """The CAP+Demo baseline is used out of order (``act`` before ``fit``)."""


class CodeExtractionError(TwolipError, ValueError):
    """A CAP+Demo reply holds no ``def policy`` code; the message is sent back to the LLM."""


class NoFeaturesError(TwolipError, ValueError):
    """No feature of a library survived filtering, so there is nothing to learn a rule over."""


class OutputError(TwolipError, OSError):
    """An output path that cannot be written (a directory, no permission, a missing device)."""


class SourceParseError(TwolipError, ValueError):
    """A source that cannot be parsed safely; ``reason`` says why, for the feature's verdict."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class ResultStoreError(TwolipError):
    """A results database that cannot be used: damaged, not a database, or holding bad records."""


class SweepError(TwolipError, ValueError):
    """A sweep that cannot be set up as asked (unknown method, impossible demonstration count)."""


class UnitError(TwolipError, ValueError):
    """A unit description (JSON) that does not describe a unit."""


class UnusableRepliesError(TwolipError):
    """Every reply to the initial prompt was unusable (empty, plain text, not the schema...)."""


# --- the LLM client ---------------------------------------------------------------------------


class LLMError(TwolipError):
    """Base of every error the LLM client raises."""


class LLMConfigError(LLMError, ValueError):
    """An LLMConfig field out of range."""


class InvalidMessagesError(LLMError, ValueError):
    """Messages that are not a non-empty list of OpenAI chat messages."""


class MissingAPIKeyError(LLMError):
    """A real request is needed but the API key's environment variable is unset or empty."""


class LLMAuthenticationError(LLMError):
    """The server rejected the API key (401) or denied it access (403)."""


class LLMConnectionError(LLMError):
    """The server could not be reached, dropped the connection or timed out (after retries)."""


class UnknownModelError(LLMError):
    """The server does not serve the configured model."""


class BudgetExhaustedError(LLMError):
    """The client already made ``LLMConfig.max_requests`` real requests."""


class OfflineCacheMissError(LLMError):
    """Offline mode, and the cache has no reply for this request."""


class LLMResponseError(LLMError):
    """Any other API error (400, 422, 5xx after retries, quota) or a malformed reply."""


ENVIRONMENT_ERRORS: tuple[type[Exception], ...] = (
    CacheFileError,
    MissingAPIKeyError,
    LLMAuthenticationError,
    LLMConnectionError,
    LLMConfigError,
    UnknownModelError,
    BudgetExhaustedError,
    OfflineCacheMissError,
)
"""Failures of the environment an experiment unit runs in (no key, no server, a used-up
budget...), not of its method: such a unit has no result, so a sweep never records one (and a
record of one that an earlier version stored does not count as finished)."""
