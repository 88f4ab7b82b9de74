"""Typed errors. Each message states what was expected, what came, and how to fix it."""

from __future__ import annotations


class TwolipError(Exception):
    """Base class of every error twolip raises on purpose (the CLI turns these into exit 2)."""


class UnknownTaskError(TwolipError, KeyError):
    """A task name that is not registered."""

    def __init__(self, name: str, known: tuple[str, ...]) -> None:
        self.name = name
        self.known = known
        super().__init__(
            f"unknown task {name!r}: expected one of {', '.join(known)}; "
            "check the spelling (names are case-sensitive)"
        )

    def __str__(self) -> str:  # KeyError would otherwise quote the whole message
        return str(self.args[0])


class InvalidGridError(TwolipError, ValueError):
    """A grid that is not a valid state of its task (bad token, ragged rows, missing pieces...)."""


class InvalidActionError(TwolipError, ValueError):
    """An action that is not a click on a cell of the grid."""


class UnsupportedStateError(TwolipError, RuntimeError):
    """A state where the original implementation crashes; we refuse it with a clear message."""


class ExpertError(TwolipError, RuntimeError):
    """The task's expert cannot act in this state (the original would crash or misbehave)."""


class InstanceFileError(TwolipError, ValueError):
    """A broken instance file; the message names the file, the instance and the problem."""


class FeatureFileError(TwolipError, ValueError):
    """A broken feature library file."""


class ModelFileError(TwolipError, ValueError):
    """A broken learned-model file."""


class LearningError(TwolipError, ValueError):
    """Learning cannot go on with what it was given (e.g. no feature survived filtering)."""
