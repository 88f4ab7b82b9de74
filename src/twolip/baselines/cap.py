"""The CAP+Demo baseline (paper Section 4.2): an LLM writes the whole policy as code.

Code as Policies with demonstrations: the LLM reads the environment description and the encoded
demonstrations (the same text TwoLIP's feature prompts use, from
:mod:`twolip.llm.encoding`) and writes ``def policy(s)`` returning the cell to click. No
feature library and no learner stand between the demonstrations and the policy.

The code is untrusted, so it goes through :func:`~twolip.features.sandbox.check_policy_source`
and runs in a :class:`~twolip.features.sandbox.FeatureSandbox` worker like any feature. Before
it is accepted it is test-run on the first demonstrated state and must name a cell on that grid;
otherwise the LLM is told the error and asked again, up to ``max_attempts`` requests. A policy
that never passes has no code, and every step it is asked for is wasted. At test time an
exception, a timeout, a value that is not a pair of ints or a cell off the grid is a wasted step
(``act`` returns None; see :data:`twolip.evaluation.ActFn`).

Departures from the authors' code (reference notes, section 6): the code runs in the sandbox
without ``numpy`` or ``math`` modules (the grid itself is a read-only numpy array, and its
allowlisted methods work); a failed step is wasted rather than replaced by a random click; the
prompt budget is ``prompt_chars`` characters rather than 40 steps per trajectory.
"""

from __future__ import annotations

import re
import textwrap
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twolip.data import Demonstration
from twolip.errors import CaPError, CodeExtractionError, InvalidSettingsError, TwolipError
from twolip.features.sandbox import FeatureSandbox
from twolip.features.sandbox_worker import (
    HELPERS,
    SAFE_ATTRIBUTES,
    SAFE_BUILTIN_NAMES,
    SAFE_EXCEPTION_NAMES,
)
from twolip.features.source_check import check_policy_source
from twolip.features.workers import SandboxLimits
from twolip.games import Action, CodeGrid, Game
from twolip.llm.client import LLMClient
from twolip.llm.config import Usage
from twolip.llm.encoding import (
    check_demo_tokens,
    encode_demonstrations,
    environment_description,
)
from twolip.llm.messages import MAX_REPROMPT_ERROR_CHARS, clip
from twolip.llm.transcripts import TranscriptWriter

__all__ = [
    "CaPPolicy",
    "extract_code",
    "policy_interface",
    "policy_prompt",
]

Messages = list[dict[str, Any]]

TRANSCRIPT_FILE = "cap_transcript.jsonl"
MAX_ERROR_KINDS = 100
"""Distinct step-error reasons counted in :attr:`CaPPolicy.step_errors`; the rest go to 'other'."""

SYSTEM = (
    "You write programmatic policies for grid games. You read an environment description and "
    "expert demonstrations, infer the expert's decision rule, and write it as one Python "
    "function that is then run, step by step, on new instances of the same game with other grid "
    "sizes and layouts."
)


# ------------------------------------------------------------------------------ prompt
def policy_interface(wall_seconds: float = SandboxLimits().wall_seconds_per_feature) -> str:
    """The policy-function contract, generated from the sandbox's allowlists."""
    helpers = ", ".join(f"{name}(r, c, s)" for name in HELPERS)
    return "\n".join(
        [
            "The policy is Python source defining exactly one function `def policy(s):` that "
            "returns the cell to click as a tuple (row, col) of two ints. No code outside the "
            "function: define any helper functions inside policy.",
            "- s: the current grid, a read-only 2-D numpy array of token strings, row 0 at the "
            "top; s[r][c] and s[r, c] both work, len(s) is the number of rows, len(s[0]) the "
            "number of columns, s.shape is (rows, columns).",
            "- Return coordinates (row, col) of a cell on the grid, never a direction word or a "
            "token name. Raising an exception, returning anything but a pair of ints, returning "
            f"a cell off the grid or running longer than {wall_seconds:g} s wastes the step: "
            "nothing happens and the step still counts.",
            f"- builtins: {', '.join(SAFE_BUILTIN_NAMES)}; exceptions: "
            f"{', '.join(SAFE_EXCEPTION_NAMES)}.",
            f"- helpers: {helpers} (out_of_bounds is True off the grid; neighbors4/neighbors8 "
            "list the on-grid neighbour cells).",
            f"- attributes and methods (read only): {', '.join(sorted(SAFE_ATTRIBUTES))}.",
            "- Not allowed (the source is refused before it runs): imports (numpy and math are "
            "not available as modules), any name not listed here (no eval, exec, getattr, open, "
            "type, print), names or attributes containing '__', classes, global/nonlocal, yield, "
            "with, async and match. Plain loops, comprehensions, lambdas and nested functions "
            "are fine.",
        ]
    )


def _user(environment: str, interface: str, demonstrations: str) -> str:
    return "\n\n".join(
        [
            f"# ENVIRONMENT\n{environment}",
            f"# POLICY INTERFACE\n{interface}",
            f"# DEMONSTRATIONS\n{demonstrations}",
            "# TASK\nInfer the rule the expert follows to choose its click and write it as "
            "`def policy(s)`, called once per step on the current state; it should return the "
            "click the expert would make. Put the rule, in a sentence or two, as the function's "
            "docstring. New instances have other grid sizes and object positions, so compute "
            "positions from the grid instead of hard-coding coordinates seen here.",
            "# OUTPUT FORMAT\nReply with one ```python code block holding only the function:\n"
            '```python\ndef policy(s):\n    """The rule, in words."""\n    ...\n'
            "    return (row, col)\n```",
        ]
    )


def _prompt(
    game: Game,
    demos: Sequence[Demonstration],
    prompt_chars: int,
    wall_seconds: float = SandboxLimits().wall_seconds_per_feature,
) -> tuple[Messages, list[str]]:
    # the shared description is worded for features; the rest of it fits a policy as it is
    environment = environment_description(game, demos).replace(
        "so features must not assume", "so the policy must not assume"
    )
    interface = policy_interface(wall_seconds)
    fixed = len(SYSTEM) + len(_user(environment, interface, ""))
    encoded = encode_demonstrations(game, demos, max(0, prompt_chars - fixed))
    user = _user(environment, interface, encoded.text)
    messages = [{"role": "system", "content": SYSTEM}, {"role": "user", "content": user}]
    return messages, encoded.omitted


def policy_prompt(
    game: Game, demos: Sequence[Demonstration], prompt_chars: int = 24_000
) -> Messages:
    """The CAP+Demo prompt as chat messages, within ``prompt_chars`` characters unless the fixed
    text alone is longer (the demonstrations get what is left)."""
    return _prompt(game, demos, prompt_chars)[0]


def _reprompt(error: str) -> str:
    return (
        f"Your policy could not be used: {clip(error, MAX_REPROMPT_ERROR_CHARS)}\n"
        "Reply again with the complete corrected function `def policy(s):` in one ```python "
        "code block, following the policy interface above."
    )


# ------------------------------------------------------------------------------ replies
# *+ (possessive): the tag and the rest of its line never trade characters (linear time).
_FENCE = re.compile(r"```[ \t]*+([A-Za-z0-9_+.-]*+)[^\n]*+\n(.*?)(?:```|\Z)", re.DOTALL)
_DEF_LINE = re.compile(r"^[ \t]*def[ \t]+policy\b", re.MULTILINE)


def extract_code(text: str) -> str:
    """The policy code in a reply: the last fenced block that defines ``policy`` (a block cut
    off by the length limit counts), else the text from a bare ``def policy`` line on."""
    blocks = [body for lang, body in _FENCE.findall(text) if lang.lower() in ("", "python", "py")]
    with_def = [b for b in blocks if _DEF_LINE.search(b)]
    if with_def:
        return textwrap.dedent(with_def[-1]).strip() + "\n"
    match = _DEF_LINE.search(text)
    if match is not None and not blocks:
        return textwrap.dedent(text[match.start() :]).strip() + "\n"
    raise CodeExtractionError(
        "no code defining `def policy(s):` found; put the function in one ```python code block"
    )


# ------------------------------------------------------------------------------ policy
class CaPPolicy:
    """CAP+Demo: a policy the LLM writes as code (see the module docstring).

    ``prompt_chars`` bounds the prompt's characters; ``max_attempts`` bounds the requests of
    :meth:`fit` (each failed reply is answered with its error). ``seed`` is recorded in the
    transcript; the request seed is the client's ``LLMConfig.seed``, so the cache key follows
    the client's configuration alone. ``limits`` are the sandbox's (``wall_seconds_per_feature``
    bounds one step). :meth:`close` stops the sandbox; the client stays the caller's.
    """

    name = "cap"

    def __init__(
        self,
        client: LLMClient,
        game: Game,
        demos: Sequence[Demonstration],
        *,
        prompt_chars: int = 24_000,
        max_attempts: int = 3,
        transcript_dir: Path | None = None,
        seed: int = 0,
        limits: SandboxLimits | None = None,
    ) -> None:
        for label, value in (("prompt_chars", prompt_chars), ("max_attempts", max_attempts)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidSettingsError(f"{label} must be an integer >= 1, got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InvalidSettingsError(f"seed must be an integer >= 0, got {seed!r}")
        if not demos or not demos[0].states:
            raise InvalidSettingsError(
                "CAP+Demo needs at least one demonstration, the first with at least one step "
                "(its first state is where a policy is test-run)"
            )
        check_demo_tokens(game, demos)
        self.client = client
        self.game = game
        self.demos = list(demos)
        self.prompt_chars = prompt_chars
        self.max_attempts = max_attempts
        self.transcript_dir = Path(transcript_dir) if transcript_dir is not None else None
        self._transcript = TranscriptWriter(self.transcript_dir, TRANSCRIPT_FILE, "CAP+Demo")
        self.seed = seed
        self.limits = limits if limits is not None else SandboxLimits()
        self.source: str | None = None
        """The accepted policy code; None before :meth:`fit` and when every attempt failed."""
        self.attempts = 0
        """Requests the last :meth:`fit` made (cache hits included)."""
        self.errors: list[str] = []
        """Why each rejected reply of the last :meth:`fit` was rejected, in order."""
        self.wasted_steps = 0
        """Steps :meth:`act` answered with None (no code, or the code failed on the state)."""
        self.step_errors: Counter[str] = Counter()
        """Why steps were wasted, with counts."""
        self._fitted = False
        self._sandbox = FeatureSandbox(self.limits, workers=1)
        """Starts its worker on the first test run, never before."""

    @property
    def usage(self) -> Usage:
        return self.client.usage

    @property
    def gave_up(self) -> bool:
        """True when fitted and no reply gave a usable policy."""
        return self._fitted and self.source is None

    # -------------------------------------------------------------------------- lifecycle
    def __enter__(self) -> CaPPolicy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the sandbox worker (idempotent); the policy cannot act afterwards."""
        self._sandbox.close()

    # -------------------------------------------------------------------------- fitting
    def fit(self) -> CaPPolicy:
        """Ask for a policy until one passes the static check and the test run, or give up.

        LLM errors (connection, budget, an offline cache miss) propagate.
        """
        messages, omitted = _prompt(
            self.game, self.demos, self.prompt_chars, self.limits.wall_seconds_per_feature
        )
        conversation = list(messages)
        self.source, self.attempts, self.errors = None, 0, []
        first = self.game.decode(self.demos[0].states[0])
        for attempt in range(1, self.max_attempts + 1):
            self.attempts = attempt
            record: dict[str, Any] = {
                "attempt": attempt,
                "seed": self.seed,
                "messages": conversation,
                "prompt_notes": list(omitted),
                "reply": None,
                "code": None,
                "error": None,
            }
            try:
                reply = self.client.complete(conversation)
            except TwolipError as exc:
                record["error"] = f"{type(exc).__name__}: {exc}"
                self._write(record)
                raise
            record["reply"], record["cached"] = reply.text, reply.cached
            error = None
            try:
                code = extract_code(reply.text)
            except CodeExtractionError as exc:
                code, error = None, str(exc)
            if code is not None:
                record["code"] = code
                error = self._trial(code, first)
            record["error"] = error
            self._write(record)
            if error is None:
                self.source = code
                break
            self.errors.append(error)
            conversation = [
                *conversation,
                {"role": "assistant", "content": reply.text},
                {"role": "user", "content": _reprompt(error)},
            ]
        self._fitted = True
        self._write(
            {
                "final": True,
                "attempts": self.attempts,
                "source": self.source,
                "gave_up": self.source is None,
            }
        )
        return self

    def _trial(self, code: str, grid: np.ndarray) -> str | None:
        """Why ``code`` is not a usable policy, or None: static check, then the test run."""
        check = check_policy_source(code, self.limits.max_source_chars)
        if not check.ok:
            return f"the code was refused: {check.reason}"
        cell, error = self._sandbox.call_policy(code, grid)
        if cell is None:
            return f"on the first demonstrated state (demonstration 1, step 0) the policy {error}"
        return None

    # -------------------------------------------------------------------------- acting
    def act(self, codes: CodeGrid, rng: np.random.Generator) -> Action | None:
        """The policy's click in ``codes``, or None (a wasted step) when it has no code or its
        code fails here; ``rng`` is unused (the code is deterministic)."""
        if not self._fitted:
            raise CaPError("CaPPolicy.act was called before fit(); call fit() first")
        if self.source is None:
            self._wasted("no policy code (every attempt failed)")
            return None
        cell, error = self._sandbox.call_policy(self.source, self.game.decode(codes))
        if cell is None:
            self._wasted(str(error))
        return cell

    def _wasted(self, reason: str) -> None:
        self.wasted_steps += 1
        if reason in self.step_errors or len(self.step_errors) < MAX_ERROR_KINDS:
            self.step_errors[reason] += 1
        else:
            self.step_errors["other"] += 1

    def summary(self) -> dict[str, Any]:
        """What the fit produced and how acting went, as plain JSON."""
        return {
            "attempts": self.attempts,
            "gave_up": self.gave_up,
            "source": self.source,
            "fit_errors": list(self.errors),
            "wasted_steps": self.wasted_steps,
            "step_errors": dict(self.step_errors.most_common(10)),
        }

    # -------------------------------------------------------------------------- transcripts
    def _write(self, record: dict[str, Any]) -> None:
        self._transcript.record(record)
