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

import ast
import json
import re
import string
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from twolip.data import ContrastiveDataset, Demonstration
from twolip.errors import TwolipError
from twolip.features.collisions import Bucket
from twolip.features.library import Feature
from twolip.features.scan_order import ScanOrderJudge, probe_states
from twolip.games import CodeGrid, Game
from twolip.induction.encoding import (
    DIRECTIONS,
    click_text,
    encode_demonstrations,
    environment_description,
    feature_interface,
    grid_text,
    state_differences,
)
from twolip.induction.llm import LLMClient, Usage
from twolip.induction.loop import Refusal, RepairRequest
from twolip.induction.replies import (
    K_VALUES,
    MAX_EXPANSIONS_PER_TEMPLATE,
    MAX_FEATURES_PER_REPLY,
    Proposal,
    ReplyError,
    read_reply,
    shortcut_rules_text,
)

Messages = list[dict[str, Any]]

POSITIVES_PER_BUCKET = 2
NEGATIVES_PER_BUCKET = 3
LIBRARY_SHARE = 0.3
"""Largest part of the repair prompt's free budget the current-library listing may take."""
MEMORY_CHARS = 2000
MAX_TRUE_FEATURES_CHARS = 1200
TRANSCRIPT_FILE = "transcript.jsonl"


class TranscriptError(TwolipError, OSError):
    """The transcript folder cannot be written."""


# ------------------------------------------------------------------------------ prompts
def load_prompt(name: str) -> tuple[string.Template, string.Template]:
    """The (system, user) templates of a prompt file shipped in ``induction/prompts``."""
    text = resources.files("twolip.induction").joinpath("prompts", name).read_text("utf-8")
    parts = re.split(r"^\[(system|user)\][ \t]*\n", text, flags=re.MULTILINE)
    sections = dict(zip(parts[1::2], parts[2::2], strict=True))
    if set(sections) != {"system", "user"}:
        raise ValueError(f"prompt {name}: expected a [system] and a [user] section")
    return string.Template(sections["system"].strip()), string.Template(sections["user"].strip())


def placeholders_text(game: Game) -> str:
    """What each template placeholder ranges over in this game."""
    tokens = ", ".join(repr(t) for t in game.tokens)
    dirs = ", ".join(f"({dr}, {dc}) {name}" for name, dr, dc in DIRECTIONS)
    ks = ", ".join(str(k) for k in K_VALUES)
    return "\n".join(
        [
            f"- ${{TOKEN}}, ${{TOKEN_A}}, ${{TOKEN_B}}: a token as a quoted string literal, one of "
            f"{tokens}; e.g. s[r][c] == ${{TOKEN}}. TOKEN_A and TOKEN_B never take the same token.",
            f"- ${{DIR}}: a direction as a tuple literal (dr, dc), one of {dirs}; e.g. "
            "dr, dc = ${DIR}.",
            f"- ${{K}}: a small integer, one of {ks}; e.g. for k in range(1, ${{K}} + 1).",
        ]
    )


def _common(game: Game, demos: Sequence[Demonstration]) -> dict[str, str]:
    return {
        "environment": environment_description(game, demos),
        "interface": feature_interface(),
        "placeholders": placeholders_text(game),
        "shortcut_rules": shortcut_rules_text("  - "),
        "max_per_template": str(MAX_EXPANSIONS_PER_TEMPLATE),
        "max_total": str(MAX_FEATURES_PER_REPLY),
    }


def _messages(system: str, user: str) -> Messages:
    return [{"role": "system", "content": system}, {"role": "user", "content": user}]


def _initial(
    game: Game, demos: Sequence[Demonstration], prompt_chars: int
) -> tuple[Messages, list[str]]:
    system_t, user_t = load_prompt("feature_generation.txt")
    values = _common(game, demos)
    system = system_t.substitute(values)
    fixed = len(system) + len(user_t.substitute(values, demonstrations=""))
    encoded = encode_demonstrations(game, demos, max(0, prompt_chars - fixed))
    user = user_t.substitute(values, demonstrations=encoded.text)
    return _messages(system, user), encoded.omitted


def initial_prompt(
    game: Game, demos: Sequence[Demonstration], prompt_chars: int = 24_000
) -> Messages:
    """The initial feature-generation prompt (E.1) as chat messages.

    The demonstrations get what ``prompt_chars`` leaves after the fixed text, so the messages
    stay within ``prompt_chars`` characters unless the fixed text alone is longer.
    """
    return _initial(game, demos, prompt_chars)[0]


# ------------------------------------------------------------------------------ library text
def _family(name: str) -> tuple[str, str]:
    """``name[token=empty]`` -> (``name``, ``token=empty``)."""
    if name.endswith("]") and "[" in name:
        base, _, rest = name.partition("[")
        return base, rest[:-1]
    return name, ""


def source_excerpt(source: str, limit: int = 160) -> str:
    """The body of a feature on one line (def line and docstring left out)."""
    lines = source.strip().splitlines()
    start = 1 if lines and lines[0].lstrip().startswith("def ") else 0
    try:
        fn = next(n for n in ast.parse(source).body if isinstance(n, ast.FunctionDef))
    except (SyntaxError, ValueError, RecursionError, MemoryError, StopIteration):
        fn = None
    if fn is not None and fn.body:
        body = fn.body
        if (
            len(body) > 1
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            body = body[1:]
        lines = source.splitlines()
        start = body[0].lineno - 1
    text = "; ".join(ln.strip() for ln in lines[start:] if ln.strip())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _families(n: int) -> str:
    return "family" if n == 1 else "families"


def library_text(library: Sequence[Feature], budget: int) -> str:
    """The current library by family: name, variants, description and a code excerpt."""
    if not library:
        return "The library is empty."
    families: dict[str, list[Feature]] = {}
    for f in library:
        families.setdefault(_family(f.name)[0], []).append(f)
    head = (
        f"{len(library)} feature(s) in {len(families)} {_families(len(families))}; "
        "name[variants]: description."
    )
    lines = [head]
    used = len(head)
    for shown, (base, members) in enumerate(families.items()):
        variants = "|".join(v for v in (_family(f.name)[1] for f in members) if v)
        if len(variants) > 120:
            variants = variants[:117] + "..."
        first = members[0]
        label = f"{base}[{variants}]" if variants else base
        count = f" ({len(members)} variants)" if len(members) > 1 else ""
        desc = (first.description or "(no description)").strip()
        desc = desc if len(desc) <= 200 else desc[:197] + "..."
        code = source_excerpt(first.source) if first.kind == "source" else first.source[:160]
        line = f"- {label}{count}: {desc} Code: `{code}`"
        left = len(families) - shown
        tail = f"(and {left} more {_families(left)} not shown)"
        if used + len(line) + 1 + len(tail) + 1 > budget and shown:
            lines.append(tail)
            break
        lines.append(line)
        used += len(line) + 1
    return "\n".join(lines)


def _names_text(names: Sequence[str], budget: int) -> str:
    out: list[str] = []
    used = 0
    for i, name in enumerate(names):
        if used + len(name) + 2 > budget:
            out.append(f"and {len(names) - i} more")
            break
        out.append(name)
        used += len(name) + 2
    return ", ".join(out) if out else "none"


# ------------------------------------------------------------------------------ examples
@dataclass(frozen=True)
class _Example:
    label: str  # P1, N2...
    row: int
    state: int
    cell: tuple[int, int]
    positive: bool


def _state_distance(a: CodeGrid, b: CodeGrid) -> int:
    """Cells that differ; boards of different sizes count as differing everywhere and more."""
    if a.shape != b.shape:
        return max(a.size, b.size) + 1
    return int(np.count_nonzero(a != b))


def representatives(
    data: ContrastiveDataset,
    bucket: Bucket,
    n_pos: int = POSITIVES_PER_BUCKET,
    n_neg: int = NEGATIVES_PER_BUCKET,
) -> tuple[list[int], list[int]]:
    """Representative positive and negative rows of a mixed bucket.

    Positives: the bucket's first, then the one from another state that differs most from its
    state. Negatives: first those in the same state as a chosen positive (the click nearest to
    that positive's click, then clicks far from those already chosen), leaving one slot when
    other states have negatives; then negatives from the states that differ most from the first
    positive's state. Ties go to the lower row, so the choice is deterministic.
    """
    rows = bucket.rows
    pos = [int(r) for r in rows[data.y[rows]]]
    neg = [int(r) for r in rows[~data.y[rows]]]
    if not pos or not neg:
        return pos[:n_pos], neg[:n_neg]
    first = pos[0]
    s0 = int(data.state_of[first])
    chosen_pos = [first]
    distance_cache: dict[int, int] = {}

    def dist(s: int) -> int:
        if s not in distance_cache:
            distance_cache[s] = _state_distance(data.states[s0], data.states[s])
        return distance_cache[s]

    others = [r for r in pos[1:] if int(data.state_of[r]) != s0]
    if others:
        chosen_pos.append(max(others, key=lambda r: (dist(int(data.state_of[r])), -r)))
    for r in pos[1:]:
        if len(chosen_pos) >= n_pos:
            break
        if r not in chosen_pos:
            chosen_pos.append(r)
    chosen_pos = chosen_pos[:n_pos]

    pos_state = {int(data.state_of[r]): r for r in reversed(chosen_pos)}
    same = [r for r in neg if int(data.state_of[r]) in pos_state]
    other = [r for r in neg if int(data.state_of[r]) not in pos_state]
    room = n_neg - 1 if other else n_neg
    chosen: list[int] = []
    if same:
        cells = data.cells

        def gap(r: int, to: int) -> int:
            return int(np.abs(cells[r] - cells[to]).sum())

        nearest = min(same, key=lambda r: (gap(r, pos_state[int(data.state_of[r])]), r))
        chosen.append(nearest)
        while len(chosen) < min(room, len(same)):
            rest = [r for r in same if r not in chosen]
            chosen.append(max(rest, key=lambda r: (min(gap(r, c) for c in chosen), -r)))
    ranked = sorted(other, key=lambda r: (-dist(int(data.state_of[r])), r))
    picked_states: set[int] = set()
    for r in ranked:  # one per state first, so the examples show different boards
        if len(chosen) >= n_neg:
            break
        if int(data.state_of[r]) not in picked_states:
            chosen.append(r)
            picked_states.add(int(data.state_of[r]))
    for r in [*ranked, *same]:
        if len(chosen) >= n_neg:
            break
        if r not in chosen:
            chosen.append(r)
    return chosen_pos, chosen[:n_neg]


# ------------------------------------------------------------------------------ transcripts
@dataclass
class _RoundMemory:
    round: int
    ids: list[str]
    names: list[str]
    r_star_before: float | None
    shortcut_rejected: list[str] = field(default_factory=list)
    gave_up: bool = False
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
    ) -> None:
        for label, value, low in (
            ("prompt_chars", prompt_chars, 1),
            ("max_attempts", max_attempts, 1),
            ("per_template", per_template, 1),
            ("max_features", max_features, 1),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{label} must be an integer >= {low}, got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        if not demos:
            raise ValueError("the proposer needs at least one demonstration to show the LLM")
        self.client = client
        self.demos = list(demos)
        self.prompt_chars = prompt_chars
        self.max_attempts = max_attempts
        self.transcript_dir = Path(transcript_dir) if transcript_dir is not None else None
        self.reject_shortcuts = reject_shortcuts
        self.seed = seed
        self.per_template = per_template
        self.max_features = max_features
        self.proposals: list[Proposal] = []
        """Every concrete feature proposed so far, with its verdict (kept, flagged, rejected)."""
        self._memory: list[_RoundMemory] = []
        self._earlier_sources: list[str] = []
        self.check_scan_order = check_scan_order
        self.probe_generated = probe_generated
        self._judge: ScanOrderJudge | None = None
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

    def _scan_judge(self, game: Game, data: ContrastiveDataset) -> ScanOrderJudge | None:
        """The scan-order check on the dataset's states and generated ones (built once)."""
        if not self.check_scan_order:
            return None
        if self._judge is None or self._judge.game is not game:
            states, labels = probe_states(
                game, data.states, generated=self.probe_generated, seed=self.seed
            )
            self._judge = ScanOrderJudge(game, states, labels)
        return self._judge

    @property
    def usage(self) -> Usage:
        return self.client.usage

    # -------------------------------------------------------------------------- protocol
    def initial(self, game: Game, data: ContrastiveDataset) -> list[Feature]:
        """Prompt E.1 with the encoded demonstrations; the features' origin is ``initial``."""
        self._check_game(game)
        messages, omitted = _initial(game, self.demos, self.prompt_chars)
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
        self._memory.append(
            _RoundMemory(
                0,
                [f.id for f in features],
                [f.name for f in features],
                None,
                [p.feature.name for p in proposals if p.status == "rejected-shortcut"],
                gave_up,
            )
        )
        return features

    def repair(self, request: RepairRequest) -> list[Feature]:
        """Prompt E.2 with the top buckets; the features' origin is ``repair-<round>``."""
        game = request.game
        self._check_game(game)
        self._settle(request)
        messages, omitted = self._repair_messages(request)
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
            )
        )
        return features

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
        judge: ScanOrderJudge | None = None,
    ) -> tuple[list[Feature], list[Proposal], bool]:
        """Ask until a usable reply or ``max_attempts``: (features, proposals, gave up)."""
        conversation = list(messages)
        rng = np.random.default_rng([self.seed, round_no])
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
                if read is not None:  # read, but nothing usable: every proposal was refused
                    record["proposals"] = [p.to_json() for p in read.proposals]
                    self.proposals.extend(read.proposals)
                    self._refused.extend(read.proposals)
                self._write(record)
                conversation = [
                    *conversation,
                    {"role": "assistant", "content": reply.text},
                    {"role": "user", "content": _reprompt(str(exc))},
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
        top = max((int(s.max()) for d in self.demos for s in d.states), default=0)
        if top >= len(game.tokens):
            raise ValueError(
                f"the demonstrations hold token code {top} but {game.name} has only "
                f"{len(game.tokens)} tokens; pass the game the demonstrations were recorded on"
            )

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
                what += f" ({_names_text(m.names, 240)})"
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
                    f"; rejected by the anti-shortcut rules: "
                    f"{_names_text(m.shortcut_rejected, 200)}"
                )
            label = "Initial library" if m.round == 0 else f"Round {m.round}"
            lines.append(f"- {label}: {line}.")
        text = "\n".join(lines) if lines else "This is the first repair round."
        return text if len(text) <= MEMORY_CHARS else "..." + text[-(MEMORY_CHARS - 3) :]

    def _repair_messages(self, request: RepairRequest) -> tuple[Messages, list[str]]:
        system_t, user_t = load_prompt("collision_repair.txt")
        values = _common(request.game, self.demos)
        values["round"] = str(request.round)
        memory = self._memory_text()
        system = system_t.substitute(values)
        fixed = len(system) + len(user_t.substitute(values, library="", memory=memory, evidence=""))
        free = max(0, self.prompt_chars - fixed)
        library = library_text(request.library, max(200, int(free * LIBRARY_SHARE)))
        evidence, omitted = encode_collisions(request, self.demos, max(0, free - len(library)))
        user = user_t.substitute(values, library=library, memory=memory, evidence=evidence)
        return _messages(system, user), omitted

    # -------------------------------------------------------------------------- transcripts
    def _write(self, record: dict[str, Any]) -> None:
        if self.transcript_dir is None:
            return
        try:
            self.transcript_dir.mkdir(parents=True, exist_ok=True)
            with (self.transcript_dir / TRANSCRIPT_FILE).open("a", encoding="utf-8") as fh:
                fh.write(json.dumps(record, ensure_ascii=False) + "\n")
            name = f"round-{record['round']:02d}-attempt-{record['attempt']}.txt"
            if record.get("messages") or record.get("reply") is not None:
                (self.transcript_dir / name).write_text(_readable(record), encoding="utf-8")
            else:
                with (self.transcript_dir / name).open("a", encoding="utf-8") as fh:
                    fh.write(f"\n=== {record['error']} ===\n")
        except OSError as exc:
            raise TranscriptError(
                f"cannot write the LLM transcript to {self.transcript_dir}: {exc}; pass a "
                "writable transcript_dir (or None for no transcript)"
            ) from exc


def _reprompt(error: str) -> str:
    return (
        f"Your reply could not be used: {error}\n"
        'Reply again with only one JSON object {"features": [{"id": "...", "name": "...", '
        '"description": "...", "source": "def f(s, a):\\n    ..."}]} and no other text.'
    )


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


# ------------------------------------------------------------------------------ evidence
def _demo_steps(data: ContrastiveDataset) -> npt.NDArray[np.int64]:
    """Step index of every state within its demonstration."""
    steps = np.zeros(len(data.states), dtype=np.int64)
    for s in range(1, len(data.states)):
        same = data.state_demo[s] == data.state_demo[s - 1]
        steps[s] = steps[s - 1] + 1 if same else 0
    return steps


def encode_collisions(
    request: RepairRequest, demos: Sequence[Demonstration], budget: int
) -> tuple[str, list[str]]:
    """The top buckets' examples as text of at most ``budget`` characters, and what was cut.

    Cuts, in order, until it fits: full grids but the first of each bucket; all full grids;
    examples down to 1 positive and 2 negatives, then 1 and 1; buckets from the last; the text.
    """
    buckets = request.collisions.mixed[: max(1, request.top_buckets)]
    if not buckets:
        return "No mixed buckets remain.", []
    levels: list[tuple[str, int, int, int]] = [
        ("all", POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET, len(buckets)),
        ("first", POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET, len(buckets)),
        ("none", POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET, len(buckets)),
        ("none", 1, 2, len(buckets)),
        ("none", 1, 1, len(buckets)),
    ]
    levels.extend(("none", 1, 1, m) for m in range(len(buckets) - 1, 0, -1))
    notes_for = {
        "first": "full grids shown only for the first state of each bucket",
        "none": "no full grids shown",
    }
    steps = _demo_steps(request.data)
    text = ""
    notes: list[str] = []
    for grids, n_pos, n_neg, n_buckets in levels:
        notes = []
        if grids in notes_for:
            notes.append(notes_for[grids])
        if (n_pos, n_neg) != (POSITIVES_PER_BUCKET, NEGATIVES_PER_BUCKET):
            notes.append(f"at most {n_pos} positive and {n_neg} negative example(s) per bucket")
        if n_buckets < len(buckets):
            notes.append(f"only the first {n_buckets} of {len(buckets)} buckets shown")
        blocks = [
            _bucket_text(request, demos, steps, i, b, grids, n_pos, n_neg)
            for i, b in enumerate(buckets[:n_buckets])
        ]
        header = (
            f"{request.collisions.n_mixed} mixed bucket(s) in all, {request.collisions.n_pairs} "
            f"positive-negative pair(s), R* = {request.collisions.r_star:.4f}. The top "
            f"{len(buckets)} by pairs follow."
        )
        if notes:
            header += " Omitted to fit the prompt budget: " + "; ".join(notes) + "."
        text = "\n\n".join([header, *blocks])
        if len(text) <= budget:
            return text, notes
    marker = "\n[... collision evidence cut here to fit the prompt budget]"
    cut = max(0, budget - len(marker))
    notes.append(f"the text after character {cut} was cut")
    return (text[:cut] + marker)[: max(0, budget)], notes


def _bucket_text(
    request: RepairRequest,
    demos: Sequence[Demonstration],
    steps: npt.NDArray[np.int64],
    index: int,
    bucket: Bucket,
    grids: str,
    n_pos: int,
    n_neg: int,
) -> str:
    data, game, library = request.data, request.game, request.library
    pos, neg = representatives(data, bucket, n_pos, n_neg)
    examples = [
        _Example(f"P{i + 1}", r, int(data.state_of[r]), _cell(data, r), True)
        for i, r in enumerate(pos)
    ] + [
        _Example(f"N{i + 1}", r, int(data.state_of[r]), _cell(data, r), False)
        for i, r in enumerate(neg)
    ]
    true_names = [library[int(j)].name for j in np.flatnonzero(request.X[bucket.rows[0]])]
    lines = [
        f"## Bucket {index + 1}: {bucket.n_pos} expert click(s) and {bucket.n_neg} other "
        f"click(s) share one feature vector ({bucket.pairs} pair(s)).",
        "Features true on every example of this bucket: "
        + _names_text(true_names, MAX_TRUE_FEATURES_CHARS)
        + ("; every other feature is false." if true_names else " (all features are false)."),
    ]
    letters: dict[int, str] = {}
    n_demos = int(data.state_demo.max()) + 1 if len(data.state_demo) else 0
    for ex in examples:
        if ex.state not in letters:
            letters[ex.state] = chr(ord("A") + len(letters))
            d = int(data.state_demo[ex.state])
            where = f"demonstration {d + 1}, step {int(steps[ex.state])}"
            if len(demos) == n_demos:
                where += f" (instance {demos[d].instance_id})"
            codes = data.states[ex.state]
            lines.append(
                f"State {letters[ex.state]} = {where}, {codes.shape[0]}x{codes.shape[1]} grid."
            )
            if grids == "all" or (grids == "first" and len(letters) == 1):
                lines.append(grid_text(game, codes))
        codes = data.states[ex.state]
        tok = game.tokens[int(codes[ex.cell])]
        kind = "positive: the expert's click" if ex.positive else "negative: not the expert's"
        lines.append(
            f"{ex.label} ({kind}) in state {letters[ex.state]}: click "
            f"({ex.cell[0]}, {ex.cell[1]}), which holds {tok}"
        )
        lines.append(click_text(game, codes, ex.cell))
        if ex is not examples[0]:
            ref = examples[0]
            ref_tok = game.tokens[int(data.states[ref.state][ref.cell])]
            if ex.state == ref.state:
                diff = (
                    f"same state as {ref.label}; clicked {tok} vs {ref_tok}; offset from "
                    f"{ref.label}'s click ({ex.cell[0] - ref.cell[0]:+d}, "
                    f"{ex.cell[1] - ref.cell[1]:+d})"
                )
            else:
                a, b = letters[ref.state], letters[ex.state]
                states_diff = state_differences(game, data.states[ref.state], codes)
                if codes.shape == data.states[ref.state].shape:
                    states_diff = f"(as token in {a}/token in {b}) {states_diff}"
                diff = f"clicked {tok} vs {ref_tok}; board {b} vs board {a}: {states_diff}"
            lines.append(f"    compared with {ref.label}: {diff}")
    return "\n".join(lines)


def _cell(data: ContrastiveDataset, row: int) -> tuple[int, int]:
    r, c = data.cells[row]
    return int(r), int(c)


__all__ = [
    "LLMProposer",
    "TranscriptError",
    "encode_collisions",
    "initial_prompt",
    "library_text",
    "load_prompt",
    "placeholders_text",
    "representatives",
    "source_excerpt",
]
