"""The LLM feature proposer (paper Sections 3.4 and 3.6, prompts of Appendix E).

:class:`LLMProposer` answers the repair loop's requests (:mod:`twolip.induction.loop`): the
initial library from the encoded demonstrations (prompt E.1), then one repair per round from the
top collision buckets (prompt E.2), showing representative positive and negative examples, the
current library by name and description, and what earlier rounds proposed and whether R* fell.

A malformed reply is sent back with what is wrong, at most ``max_attempts`` times per round; a
round that still fails proposes nothing and the loop goes on. Errors of the LLM client itself
(connection, budget, offline cache miss) propagate as :class:`~twolip.errors.TwolipError`, which
the loop turns into a clean stop. Every prompt and reply is written to ``transcript_dir``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset, Demonstration
from twolip.errors import InvalidSettingsError, TwolipError, UnusableRepliesError
from twolip.features.behaviour import BehaviourJudge, expert_clicks
from twolip.features.library import Feature
from twolip.games import Game
from twolip.induction.evidence import encode_collisions
from twolip.induction.loop import Refusal, RepairRequest
from twolip.induction.prompting import (
    Messages,
    chat,
    common_values,
    initial_messages,
    library_text,
    load_prompt,
    names_text,
    reprompt,
)
from twolip.induction.replies import (
    MAX_EXPANSIONS_PER_TEMPLATE,
    MAX_FEATURES_PER_REPLY,
    Proposal,
    ReplyError,
    read_reply,
)
from twolip.llm.client import LLMClient
from twolip.llm.config import Usage
from twolip.llm.encoding import (
    check_demo_tokens,
)
from twolip.llm.messages import clip
from twolip.llm.transcripts import TranscriptWriter

LIBRARY_SHARE = 0.3
"""Largest part of the repair prompt's free budget the current-library listing may take."""
MEMORY_CHARS = 2000
MAX_REASON_CHARS = 500
"""Of one refusal's reason in the round memory: the rule, the move or state, the two values."""
TRANSCRIPT_FILE = "transcript.jsonl"


MAX_ECHO_CHARS = 30_000
"""How much of an unusable reply goes back to the LLM with the re-prompt (a 5 MB reply would
otherwise be resent with every later attempt)."""


def _first_refusal(proposals: Sequence[Proposal]) -> str:
    """``name: reason`` of the first proposal refused as a shortcut, or ""."""
    return next(
        (f"{p.feature.name}: {p.reason}" for p in proposals if p.status == "rejected-shortcut"),
        "",
    )


def _echo(text: str) -> str:
    return clip(text, MAX_ECHO_CHARS)


# ------------------------------------------------------------------------------ transcripts
@dataclass
class _RoundMemory:
    round: int
    ids: list[str]
    names: list[str]
    r_star_before: float | None
    shortcut_rejected: list[str] = field(default_factory=list)
    gave_up: bool = False
    shortcut_reason: str = ""
    """Why the first rejected feature was refused (the rule and its evidence), to act on."""
    r_star_after: float | None = None
    kept: int | None = None


class LLMProposer:
    """Proposes features with an LLM; implements :class:`~twolip.induction.loop.Proposer`.

    ``demos`` are what the prompts show (the loop's dataset should come from the same ones).
    ``prompt_chars`` bounds each prompt's characters; ``max_attempts`` bounds the requests per
    round (a malformed reply is answered with its error); ``reject_shortcuts`` False keeps
    features that break the anti-shortcut rules, flagged in their description, instead of
    dropping them; ``seed`` drives which combinations are kept when a template expands past its
    cap. Every concrete feature and its verdict stays in :attr:`proposals`.
    """

    name = "llm"
    judges_features = True
    """The repair loop judges each feature (and template expansion) of a reply on its own."""

    def __init__(
        self,
        client: LLMClient,
        demos: Sequence[Demonstration],
        *,
        prompt_chars: int = 24_000,
        max_attempts: int = 3,
        transcript_dir: Path | None = None,
        reject_shortcuts: bool = True,
        seed: int = 0,
        per_template: int = MAX_EXPANSIONS_PER_TEMPLATE,
        max_features: int = MAX_FEATURES_PER_REPLY,
        check_scan_order: bool = True,
        probe_generated: int = 6,
        check_moved_board: bool = True,
    ) -> None:
        for label, value, low in (
            ("prompt_chars", prompt_chars, 1),
            ("max_attempts", max_attempts, 1),
            ("per_template", per_template, 1),
            ("max_features", max_features, 1),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InvalidSettingsError(f"{label} must be an integer >= {low}, got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InvalidSettingsError(f"seed must be an integer >= 0, got {seed!r}")
        if not demos:
            raise InvalidSettingsError(
                "the proposer needs at least one demonstration to show the LLM"
            )
        self.client = client
        self.demos = list(demos)
        self.prompt_chars = prompt_chars
        self.max_attempts = max_attempts
        self.transcript_dir = Path(transcript_dir) if transcript_dir is not None else None
        self._transcript = TranscriptWriter(self.transcript_dir, TRANSCRIPT_FILE, "LLM")
        self.reject_shortcuts = reject_shortcuts
        self.seed = seed
        self.per_template = per_template
        self.max_features = max_features
        self.proposals: list[Proposal] = []
        """Every concrete feature proposed so far, with its verdict (kept, flagged, rejected)."""
        self._memory: list[_RoundMemory] = []
        self._earlier_sources: list[str] = []
        self._last_problem = "none"
        self.check_scan_order = check_scan_order
        self.probe_generated = probe_generated
        self.check_moved_board = check_moved_board
        self._judge: BehaviourJudge | None = None
        self._refused: list[Proposal] = []

    def take_refusals(self, stage: str) -> list[Refusal]:
        """The proposals refused since the last call (shortcuts, duplicates within replies)."""
        out = [
            Refusal(
                stage,
                p.feature.id,
                p.feature.name,
                "shortcut" if p.status == "rejected-shortcut" else "duplicate",
                p.reason,
            )
            for p in self._refused
        ]
        self._refused = []
        return out

    def _scan_judge(self, game: Game, data: ContrastiveDataset) -> BehaviourJudge | None:
        """The behavioural checks (scan order, moved board) on the dataset's states (built
        once)."""
        if not (self.check_scan_order or self.check_moved_board):
            return None
        if self._judge is None or self._judge.game is not game:
            self._judge = BehaviourJudge(
                game,
                data.states,
                expert_clicks(data),
                scan_order=self.check_scan_order,
                moved_board=self.check_moved_board,
                generated=self.probe_generated,
                seed=self.seed,
            )
        return self._judge

    @property
    def usage(self) -> Usage:
        return self.client.usage

    # -------------------------------------------------------------------------- protocol
    def initial(self, game: Game, data: ContrastiveDataset) -> list[Feature]:
        """Prompt E.1 with the encoded demonstrations; the features' origin is ``initial``."""
        self._check_game(game)
        messages, omitted = initial_messages(game, self.demos, self.prompt_chars)
        features, proposals, gave_up = self._ask(
            0,
            messages,
            game,
            origin="initial",
            id_prefix="f",
            taken=(),
            existing=(),
            notes=omitted,
            judge=self._scan_judge(game, data),
        )
        if gave_up:  # no library to start from: say why, not "no feature survived filtering"
            folder = self.transcript_dir
            where = f"; every prompt and reply is in {folder}" if folder is not None else ""
            raise UnusableRepliesError(
                f"the LLM's replies were unusable: {self.max_attempts} attempt(s) at the initial "
                f"prompt gave no usable feature (last problem: {self._last_problem[:300]}); "
                'expected a JSON object {"features": [...]}; check that the model follows '
                f"instructions (a stronger model, or --model){where}"
            )
        self._memory.append(
            _RoundMemory(
                0,
                [f.id for f in features],
                [f.name for f in features],
                None,
                [p.feature.name for p in proposals if p.status == "rejected-shortcut"],
                gave_up,
                shortcut_reason=_first_refusal(proposals),
            )
        )
        return features

    def repair(self, request: RepairRequest) -> list[Feature]:
        """Prompt E.2 with the top buckets; the features' origin is ``repair-<round>``."""
        game = request.game
        self._check_game(game)
        self._settle(request)
        messages, omitted = self._repairchat(request)
        k = request.round
        features, proposals, gave_up = self._ask(
            k,
            messages,
            game,
            origin=f"repair-{k}",
            id_prefix=f"r{k}f",
            taken=[f.id for f in request.library],
            existing=[f.source for f in request.library if f.kind == "source"],
            notes=omitted,
            judge=self._scan_judge(game, request.data),
        )
        self._memory.append(
            _RoundMemory(
                k,
                [f.id for f in features],
                [f.name for f in features],
                request.collisions.r_star,
                [p.feature.name for p in proposals if p.status == "rejected-shortcut"],
                gave_up,
                shortcut_reason=_first_refusal(proposals),
            )
        )
        return features

    def values_of(
        self, features: list[Feature], data: ContrastiveDataset
    ) -> npt.NDArray[np.bool_] | None:
        """None: the LLM's features are evaluated by the loop, in the sandbox."""
        return None

    # -------------------------------------------------------------------------- asking
    def _ask(
        self,
        round_no: int,
        messages: Messages,
        game: Game,
        *,
        origin: str,
        id_prefix: str,
        taken: Sequence[str],
        existing: Sequence[str],
        notes: Sequence[str],
        judge: BehaviourJudge | None = None,
    ) -> tuple[list[Feature], list[Proposal], bool]:
        """Ask until a usable reply or ``max_attempts``: (features, proposals, gave up)."""
        conversation = list(messages)
        rng = np.random.default_rng([self.seed, round_no])
        taken = list(taken)  # grows by each refused attempt's ids: every proposal has its own
        for attempt in range(1, self.max_attempts + 1):
            record: dict[str, Any] = {
                "round": round_no,
                "attempt": attempt,
                "messages": conversation,
                "reply": None,
                "error": None,
                "prompt_notes": list(notes),
            }
            try:
                reply = self.client.complete(conversation)
            except TwolipError as exc:
                record["error"] = f"{type(exc).__name__}: {exc}"
                self._write(record)
                raise
            record["reply"] = reply.text
            record["cached"] = reply.cached
            read = None
            try:
                read = read_reply(
                    reply.text,
                    game.tokens,
                    origin=origin,
                    id_prefix=id_prefix,
                    taken_ids=taken,
                    existing_sources=[*existing, *self._earlier_sources],
                    reject_shortcuts=self.reject_shortcuts,
                    per_template=self.per_template,
                    total=self.max_features,
                    rng=rng,
                    judge=judge.judge if judge is not None else None,
                )
                if not read.features:
                    raise ReplyError(
                        "no usable feature in the reply: " + "; ".join(read.notes or ["none"])
                    )
            except ReplyError as exc:
                record["error"] = str(exc)
                self._last_problem = str(exc)
                if read is not None:  # read, but nothing usable: every proposal was refused
                    record["proposals"] = [p.to_json() for p in read.proposals]
                    self.proposals.extend(read.proposals)
                    self._refused.extend(read.proposals)
                    taken += [p.feature.id for p in read.proposals]
                self._write(record)
                conversation = [
                    *conversation,
                    {"role": "assistant", "content": _echo(reply.text)},
                    {"role": "user", "content": reprompt(str(exc))},
                ]
                continue
            record["reply_notes"] = read.notes
            record["proposals"] = [p.to_json() for p in read.proposals]
            self._write(record)
            self.proposals.extend(read.proposals)
            self._refused.extend(p for p in read.proposals if not p.usable)
            self._earlier_sources.extend(p.feature.source for p in read.proposals if p.usable)
            return read.features, read.proposals, False
        self._write(
            {
                "round": round_no,
                "attempt": self.max_attempts,
                "messages": [],
                "reply": None,
                "error": f"gave up after {self.max_attempts} attempt(s); this round adds nothing",
            }
        )
        return [], [], True

    def _check_game(self, game: Game) -> None:
        check_demo_tokens(game, self.demos)

    # -------------------------------------------------------------------------- repair prompt
    def _settle(self, request: RepairRequest) -> None:
        """Fill in what became of the previous round now that the loop has judged it."""
        ids = {f.id for f in request.library}
        for memory in self._memory:
            if memory.kept is None:
                memory.kept = sum(i in ids for i in memory.ids)
                memory.r_star_after = request.collisions.r_star

    def _memory_text(self) -> str:
        lines = []
        for m in self._memory[-8:]:
            what = f"proposed {len(m.ids)} feature(s)"
            if m.names:
                what += f" ({names_text(m.names, 240)})"
            if m.gave_up:
                line = f"no usable reply after {self.max_attempts} attempt(s)"
            elif m.round == 0:
                line = f"{what}; {m.kept} passed filtering into the initial library"
                if m.r_star_after is not None:
                    line += f" (R* {m.r_star_after:.4f})"
            elif m.kept:
                line = f"{what}; accepted: R* fell from {m.r_star_before:.4f} to "
                line += f"{m.r_star_after:.4f}"
            else:
                line = (
                    f"{what}; not accepted: R* stayed at {m.r_star_before:.4f} (they split no "
                    "collision, or were constant, duplicates or failed to run)"
                )
            if m.shortcut_rejected:
                line += (
                    f"; rejected by the anti-shortcut rules: {names_text(m.shortcut_rejected, 200)}"
                )
                if m.shortcut_reason:
                    line += f" ({clip(m.shortcut_reason, MAX_REASON_CHARS)})"
            label = "Initial library" if m.round == 0 else f"Round {m.round}"
            lines.append(f"- {label}: {line}.")
        text = "\n".join(lines) if lines else "This is the first repair round."
        return text if len(text) <= MEMORY_CHARS else "..." + text[-(MEMORY_CHARS - 3) :]

    def _repairchat(self, request: RepairRequest) -> tuple[Messages, list[str]]:
        system_t, user_t = load_prompt("collision_repair.txt")
        values = common_values(request.game, self.demos)
        values["round"] = str(request.round)
        memory = self._memory_text()
        system = system_t.substitute(values)
        fixed = len(system) + len(user_t.substitute(values, library="", memory=memory, evidence=""))
        free = max(0, self.prompt_chars - fixed)
        library = library_text(request.library, max(200, int(free * LIBRARY_SHARE)))
        evidence, omitted = encode_collisions(request, self.demos, max(0, free - len(library)))
        user = user_t.substitute(values, library=library, memory=memory, evidence=evidence)
        return chat(system, user), omitted

    # -------------------------------------------------------------------------- transcripts
    def _write(self, record: dict[str, Any]) -> None:
        self._transcript.record(record)
        name = f"round-{record['round']:02d}-attempt-{record['attempt']}.txt"
        if record.get("messages") or record.get("reply") is not None:
            self._transcript.write_text(name, _readable(record))
        else:
            self._transcript.write_text(name, f"\n=== {record['error']} ===\n", append=True)


def _readable(record: dict[str, Any]) -> str:
    parts = [f"=== round {record['round']}, attempt {record['attempt']} ==="]
    for m in record.get("messages") or []:
        parts.append(f"--- {m.get('role')} ---\n{m.get('content')}")
    if record.get("reply") is not None:
        cached = " (from the cache)" if record.get("cached") else ""
        parts.append(f"--- reply{cached} ---\n{record['reply']}")
    if record.get("error"):
        parts.append(f"--- error ---\n{record['error']}")
    if record.get("reply_notes"):
        parts.append("--- notes ---\n" + "\n".join(record["reply_notes"]))
    if record.get("proposals"):
        lines = [
            f"{p['id']}\t{p['status']}\t{p['name']}" + (f"\t{p['reason']}" if p["reason"] else "")
            for p in record["proposals"]
        ]
        parts.append("--- proposals ---\n" + "\n".join(lines))
    return "\n\n".join(parts) + "\n"
