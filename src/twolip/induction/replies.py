"""Reading LLM replies: JSON extraction, schema checks, template expansion, shortcut checks.

A reply must hold a JSON object ``{"features": [{"id", "name", "source", "description"?}]}``
(paper Appendix E), bare, inside a ```json fence or with prose around it. Whatever is wrong
with it becomes one :class:`ReplyError` whose message is sent back to the LLM as the re-prompt.

Sources are never executed here, only parsed: a source that does not even parse is kept and the
sandbox rejects it later with its own reason. A source may be a *template* with placeholders
(see :data:`PLACEHOLDERS`), expanded into one concrete feature per combination of values.
Each concrete source then goes through the anti-shortcut rules of :data:`SHORTCUT_RULES`
(paper Appendix G), which reject features that memorise positions rather than relations.
"""

from __future__ import annotations

import ast
import functools
import itertools
import json
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from twolip.errors import TwolipError
from twolip.features.library import Feature, source_log_prior
from twolip.features.source_check import MAX_SOURCE_CHARS
from twolip.features.source_parse import SourceParseError, parse_source
from twolip.llm.views import DIRECTIONS

# ------------------------------------------------------------------------------ placeholders
K_VALUES: tuple[int, ...] = (1, 2, 3, 4, 5)
PLACEHOLDERS: tuple[str, ...] = ("TOKEN", "TOKEN_A", "TOKEN_B", "DIR", "K")
"""Template placeholders, written ``${NAME}``: TOKEN, TOKEN_A, TOKEN_B range over the game's
tokens (as quoted string literals; TOKEN_A and TOKEN_B are never the same token), DIR over the
8 directions (as a tuple literal ``(dr, dc)``), K over :data:`K_VALUES`."""
MAX_EXPANSIONS_PER_TEMPLATE = 64
MAX_FEATURES_PER_REPLY = 400
MAX_LISTED_PROBLEMS = 12
MAX_NAME_CHARS = 200
MAX_DESCRIPTION_CHARS = 1000
"""Names and descriptions from a reply are cut to these lengths: they are echoed into every
later prompt, the transcript and the model."""

_PLACEHOLDER = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")
_QUOTED = re.compile(r"""(['"])\$\{(TOKEN(?:_A|_B)?)\}\1""")
_BARE = re.compile(r"\$(TOKEN_A|TOKEN_B|TOKEN|DIR|K)\b")


class ReplyError(TwolipError, ValueError):
    """A reply that cannot be used; the message says what is wrong (it is the re-prompt)."""


@dataclass(frozen=True)
class FeatureSpec:
    """One entry of a reply, as the LLM wrote it (``source`` may be a template)."""

    id: str
    name: str
    source: str
    description: str = ""


# ------------------------------------------------------------------------------ JSON
_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_-]*)[ \t]*\r?\n(.*?)```", re.DOTALL)
_DECODER = json.JSONDecoder(strict=False)  # tolerate raw newlines/tabs inside strings
_MAX_SCAN_STARTS = 50


def extract_json(text: str) -> Any:
    """The JSON object in a reply: the whole text, a fenced block, or the first object in prose.

    An object with a ``features`` key wins over other objects found on the way.
    """
    if not isinstance(text, str) or not text.strip():
        raise ReplyError('the reply is empty; expected a JSON object {"features": [...]}')
    found: list[Any] = []
    first_error: str | None = None

    def attempt(candidate: str) -> bool:
        nonlocal first_error
        try:
            value = _DECODER.decode(candidate.strip())
        except json.JSONDecodeError as exc:
            if first_error is None:
                first_error = f"line {exc.lineno}, column {exc.colno}: {exc.msg}"
            return False
        except RecursionError:  # JSON nested thousands deep: refused like any bad JSON
            first_error = first_error or "JSON nested too deeply"
            return False
        found.append(value)
        return isinstance(value, dict) and "features" in value

    if attempt(text):
        return found[-1]
    for match in _FENCE.finditer(text):
        if attempt(match.group(2)):
            return found[-1]
    starts = [m.start() for m in re.finditer(r"\{", text)][:_MAX_SCAN_STARTS]
    for i in starts:
        try:
            value, _ = _DECODER.raw_decode(text, i)
        except json.JSONDecodeError as exc:
            if first_error is None:
                first_error = f"line {exc.lineno}, column {exc.colno}: {exc.msg}"
            continue
        except RecursionError:
            first_error = first_error or "JSON nested too deeply"
            continue
        found.append(value)
        if isinstance(value, dict) and "features" in value:
            return value
    dicts = [v for v in found if isinstance(v, dict)]
    if dicts:
        return dicts[0]
    if found:
        return found[0]
    raise ReplyError(
        "the reply holds no valid JSON object"
        + (f" (JSON error at {first_error})" if first_error else "")
        + '; expected a JSON object {"features": [...]}, with strings escaped as JSON requires '
        '(newlines in a source as \\n, quotes as \\")'
    )


def parse_reply(text: str) -> list[FeatureSpec]:
    """The feature entries of a reply, or a ReplyError listing every schema problem."""
    data = extract_json(text)
    expected = (
        'expected a JSON object {"features": [{"id": "...", "name": "...", "source": "def '
        'f(s, a): ...", "description": "..."}]}'
    )
    if not isinstance(data, dict):
        raise ReplyError(f"the JSON is a {type(data).__name__}, not an object; {expected}")
    items = data.get("features")
    if items is None:
        keys = ", ".join(repr(k) for k in list(data)[:5]) or "none"
        raise ReplyError(f"the JSON object has no 'features' key (keys: {keys}); {expected}")
    if not isinstance(items, list):
        raise ReplyError(f"'features' is a {type(items).__name__}, not a list; {expected}")
    if not items:
        raise ReplyError(f"'features' is an empty list; propose at least one feature; {expected}")
    problems: list[str] = []
    specs: list[FeatureSpec] = []
    for pos, item in enumerate(items):
        where = f"features[{pos}]"
        if not isinstance(item, dict):
            problems.append(f"{where} is a {type(item).__name__}, not an object")
            continue
        bad = False
        for key in ("id", "name", "source"):
            value = item.get(key)
            if not isinstance(value, str) or not value.strip():
                got = "missing" if key not in item else f"a {type(value).__name__} {value!r:.40}"
                problems.append(f"{where}.{key} must be a non-empty string, got {got}")
                bad = True
        description = item.get("description", "")
        if description is None:
            description = ""
        if not isinstance(description, str):
            problems.append(f"{where}.description must be a string if given")
            bad = True
        if bad:
            continue
        source = item["source"]
        if len(source) > MAX_SOURCE_CHARS:
            problems.append(
                f"{where}.source is {len(source)} characters; the limit is {MAX_SOURCE_CHARS}"
            )
            continue
        unknown = sorted(set(_PLACEHOLDER.findall(source)) - set(PLACEHOLDERS))
        if unknown:
            names = ", ".join("${" + u + "}" for u in unknown)
            problems.append(
                f"{where} ({item['id']}) uses unknown placeholder(s) {names}; allowed: "
                + ", ".join("${" + p + "}" for p in PLACEHOLDERS)
            )
            continue
        specs.append(
            FeatureSpec(
                _cut(item["id"].strip(), MAX_NAME_CHARS),
                _cut(item["name"].strip(), MAX_NAME_CHARS),
                source,
                _cut(description, MAX_DESCRIPTION_CHARS),
            )
        )
    if problems:
        shown = problems[:MAX_LISTED_PROBLEMS]
        more = len(problems) - len(shown)
        raise ReplyError(
            f"{len(problems)} problem(s) in the reply: "
            + "; ".join(shown)
            + (f"; and {more} more" if more > 0 else "")
        )
    return specs


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ------------------------------------------------------------------------------ expansion
@dataclass(frozen=True)
class Expansion:
    """One concrete feature from a template: the values it bound, e.g. (("token", "empty"),)."""

    spec: FeatureSpec
    name: str
    source: str
    bindings: tuple[tuple[str, str], ...] = ()


def normalize_placeholders(source: str) -> str:
    """``'${TOKEN}'`` and ``$TOKEN`` -> ``${TOKEN}`` (the placeholder already is a literal)."""
    return _BARE.sub(r"${\1}", _QUOTED.sub(r"${\2}", source))


def placeholders_in(source: str) -> list[str]:
    """Known placeholders of a (normalized) source, in :data:`PLACEHOLDERS` order."""
    used = set(_PLACEHOLDER.findall(source))
    return [p for p in PLACEHOLDERS if p in used]


def _values(placeholder: str, tokens: Sequence[str]) -> list[tuple[str, str]]:
    """(label, literal) pairs a placeholder ranges over."""
    if placeholder.startswith("TOKEN"):
        return [(tok, repr(tok)) for tok in tokens]
    if placeholder == "DIR":
        return [(name, f"({dr}, {dc})") for name, dr, dc in DIRECTIONS]
    return [(str(k), str(k)) for k in K_VALUES]


def _literal(values: dict[str, str], match: re.Match[str]) -> str:
    return values[match.group(1)]


def expand_template(
    spec: FeatureSpec,
    tokens: Sequence[str],
    *,
    cap: int = MAX_EXPANSIONS_PER_TEMPLATE,
    rng: np.random.Generator | None = None,
) -> tuple[list[Expansion], str | None]:
    """The concrete features of one template, named ``name[token=empty,dir=up]``, and a note
    when the cap cut them: then ``cap`` combinations are sampled with ``rng`` (the first ``cap``
    without one), kept in enumeration order."""
    source = normalize_placeholders(spec.source)
    used = placeholders_in(source)
    if not used:
        return [Expansion(spec, spec.name, source)], None
    combos = [
        combo
        for combo in itertools.product(*(_values(p, tokens) for p in used))
        if not (
            "TOKEN_A" in used
            and "TOKEN_B" in used
            and combo[used.index("TOKEN_A")][0] == combo[used.index("TOKEN_B")][0]
        )
    ]
    note = None
    if len(combos) > cap:
        if rng is None:
            keep = list(range(cap))
        else:
            keep = sorted(int(i) for i in rng.choice(len(combos), size=cap, replace=False))
        note = (
            f"{spec.id}: {len(combos)} combinations of {', '.join(used)}, more than the cap of "
            f"{cap}; {cap} {'sampled' if rng is not None else 'kept'}"
        )
        combos = [combos[i] for i in keep]
    out = []
    for combo in combos:
        values = {p: literal for p, (_, literal) in zip(used, combo, strict=True)}
        concrete = _PLACEHOLDER.sub(functools.partial(_literal, values), source)
        bindings = tuple((p.lower(), label) for p, (label, _) in zip(used, combo, strict=True))
        label = ",".join(f"{k}={v}" for k, v in bindings)
        out.append(Expansion(spec, f"{spec.name}[{label}]", concrete, bindings))
    return out, note


def expand_all(
    specs: Sequence[FeatureSpec],
    tokens: Sequence[str],
    *,
    per_template: int = MAX_EXPANSIONS_PER_TEMPLATE,
    total: int = MAX_FEATURES_PER_REPLY,
    rng: np.random.Generator | None = None,
) -> tuple[list[Expansion], list[str]]:
    """Every template expanded; beyond ``total`` features, expansions are taken round-robin
    over the templates (so each template keeps some), in reply order."""
    per: list[list[Expansion]] = []
    notes: list[str] = []
    for spec in specs:
        expansions, note = expand_template(spec, tokens, cap=per_template, rng=rng)
        per.append(expansions)
        if note:
            notes.append(note)
    count = sum(len(e) for e in per)
    if count <= total:
        return [e for group in per for e in group], notes
    quota = [0] * len(per)
    left = total
    for depth in itertools.count():
        if left == 0:
            break
        for i, group in enumerate(per):
            if left and depth < len(group):
                quota[i] += 1
                left -= 1
    notes.append(
        f"the reply expands to {count} features, more than the cap of {total}; kept {total} "
        "(taken round-robin over the templates)"
    )
    return [e for group, q in zip(per, quota, strict=True) for e in group[:q]], notes


# ------------------------------------------------------------------------------ shortcuts
ShortcutRule = Literal[
    "coordinate-constant", "literal-cell-index", "board-size-constant", "scan-order-anchor"
]

SHORTCUT_RULES: dict[str, str] = {
    "coordinate-constant": (
        "no comparison of a clicked coordinate (a[0], a[1], names unpacked from a, those plus "
        "or minus a constant, and full-row/column loop indices) with an integer constant other "
        "than -1, 0 or 1, including `in` tests against literal lists or ranges and (r, c) == "
        "(3, 4); compare with the border (0, len(s) - 1) or with other cells instead"
    ),
    "literal-cell-index": (
        "no indexing of the grid or one of its rows with a literal other than 0 or -1 (the "
        "borders): s[3][4], s[r][2], s[2:5] are refused, s[r + 1][c] and s[0] are fine"
    ),
    "board-size-constant": (
        "no comparison of the board size (len(s), len(s[0]), s.shape, s.size, names holding "
        "them) with an integer constant other than 0 or 1"
    ),
    "scan-order-anchor": (
        "no result that depends on which cell a scan over the whole grid meets first: inside "
        "two nested loops over all rows and all columns (or one loop over all cells), no "
        "`return` of an expression using the loop variables and no storing the loop variables "
        "then `break`; no next(...), [0], min/max of positions, or [0] of a saved position "
        "list from such a scan; no argmax/argmin on the grid. Existential checks (`return "
        "True` when some cell qualifies), counts and min/max of distances are fine"
    ),
}
"""The anti-shortcut rules (paper Appendix G: no coordinates, board sizes or scan-order anchors),
stated as they are enforced; :func:`check_shortcuts` applies them to a parsed source."""


def shortcut_rules_text(bullet: str = "- ") -> str:
    """The rules as a bullet list for prompts."""
    return "\n".join(f"{bullet}{rule}: {text}" for rule, text in SHORTCUT_RULES.items())


@dataclass(frozen=True)
class ShortcutFlag:
    """One rule a source breaks, where, and the offending code."""

    rule: str
    line: int
    code: str

    def __str__(self) -> str:
        return f"{self.rule} at line {self.line}: `{self.code}`"


def _int_const(node: ast.AST) -> int | None:
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return int(node.value)
    if (
        isinstance(node, ast.UnaryOp)
        and isinstance(node.op, ast.USub | ast.UAdd)
        and isinstance(node.operand, ast.Constant)
        and type(node.operand.value) is int
    ):
        return -int(node.operand.value) if isinstance(node.op, ast.USub) else node.operand.value
    return None


def _const_ints(node: ast.AST) -> list[int]:
    """Integer literals in a literal container (nested tuples/lists/sets) or range(...) call."""
    value = _int_const(node)
    if value is not None:
        return [value]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        elements = [_const_ints(e) for e in node.elts]
        if any(not e for e in elements):
            return []
        return [v for e in elements for v in e]
    if isinstance(node, ast.Call) and _call_name(node) == "range" and node.args:
        values = [_int_const(a) for a in node.args]
        if all(v is not None for v in values):
            return [v for v in values if v is not None]
    return []


def _call_name(node: ast.AST) -> str | None:
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        return node.func.id
    return None


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _holds(value: ast.AST, names: set[str]) -> bool:
    """``value`` is one of ``names`` or a tuple/list with one of them as an element: it stores
    a loop position (``pos = (i, j)``), unlike a value computed from it (``d = abs(i - r)``)."""
    if isinstance(value, ast.Name):
        return value.id in names
    if isinstance(value, ast.Tuple | ast.List):
        return any(isinstance(e, ast.Name) and e.id in names for e in value.elts)
    return False


Flag = Callable[[str, ast.AST], None]


class _Shortcuts:
    """One pass of facts about a source (which names hold coordinates, sizes, rows...), then
    the four rules."""

    def __init__(self, tree: ast.Module) -> None:
        self.tree = tree
        fn = next((n for n in tree.body if isinstance(n, ast.FunctionDef)), None)
        params = [p.arg for p in (fn.args.posonlyargs + fn.args.args)] if fn else []
        self.grid = {params[0] if params else "s"}
        self.action = {params[1] if len(params) > 1 else "a"}
        self.coords: set[str] = set()
        self.sizes: set[str] = set()
        self.rows: set[str] = set()
        self.positions: set[str] = set()
        self.nodes = list(ast.walk(tree))
        self.parent: dict[ast.AST, ast.AST] = {}
        for node in self.nodes:
            for child in ast.iter_child_nodes(node):
                self.parent[child] = node
        for _ in range(6):  # names flow through a few assignments at most
            before = (len(self.coords), len(self.sizes), len(self.rows), len(self.grid))
            self._learn()
            if before == (len(self.coords), len(self.sizes), len(self.rows), len(self.grid)):
                break

    # -------------------------------------------------------------- what expressions are
    def is_grid(self, node: ast.AST) -> bool:
        return isinstance(node, ast.Name) and node.id in self.grid

    def is_row(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.rows
        return (
            isinstance(node, ast.Subscript)
            and self.is_grid(node.value)
            and not isinstance(node.slice, ast.Slice | ast.Tuple)
        )

    def is_coord(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.coords
        if isinstance(node, ast.Subscript):
            return (
                isinstance(node.value, ast.Name)
                and node.value.id in self.action
                and _int_const(node.slice) in (0, 1)
            )
        if _call_name(node) == "int" and isinstance(node, ast.Call) and len(node.args) == 1:
            return self.is_coord(node.args[0])
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add | ast.Sub):
            return (self.is_coord(node.left) and _int_const(node.right) is not None) or (
                _int_const(node.left) is not None and self.is_coord(node.right)
            )
        return False

    def is_coord_pair(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.action
        if isinstance(node, ast.Call) and _call_name(node) in ("tuple", "list") and node.args:
            return self.is_coord_pair(node.args[0])
        if isinstance(node, ast.Tuple | ast.List) and len(node.elts) == 2:
            return all(self.is_coord(e) for e in node.elts)
        return False

    def is_size(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.sizes
        if isinstance(node, ast.Call) and _call_name(node) in ("len", "int") and node.args:
            arg = node.args[0]
            if _call_name(node) == "int":
                return self.is_size(arg)
            return self.is_grid(arg) or self.is_row(arg)
        if isinstance(node, ast.Attribute):
            return node.attr == "size" and self.is_grid(node.value)
        if isinstance(node, ast.Subscript):
            return (
                isinstance(node.value, ast.Attribute)
                and node.value.attr == "shape"
                and self.is_grid(node.value.value)
            )
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add | ast.Sub):
            return (self.is_size(node.left) and _int_const(node.right) is not None) or (
                _int_const(node.left) is not None and self.is_size(node.right)
            )
        return False

    def is_area(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Attribute):
            return node.attr == "size" and self.is_grid(node.value)
        return (
            isinstance(node, ast.BinOp)
            and isinstance(node.op, ast.Mult)
            and self.is_size(node.left)
            and self.is_size(node.right)
        )

    def axis(self, it: ast.AST) -> str | None:
        """ "axis" for an iterable over a whole row or column, "all" for one over every cell."""
        if isinstance(it, ast.Call) and _call_name(it) == "range":
            args = it.args
            stop = args[0] if len(args) == 1 else args[1] if len(args) == 2 else None
            if stop is None or (len(args) == 2 and _int_const(args[0]) != 0):
                return None
            if self.is_area(stop):
                return "all"
            return "axis" if self.is_size(stop) else None
        if isinstance(it, ast.Call) and _call_name(it) == "enumerate" and it.args:
            return self.axis(it.args[0])
        if self.is_grid(it) or self.is_row(it):
            return "axis"
        if (
            isinstance(it, ast.Call)
            and isinstance(it.func, ast.Attribute)
            and it.func.attr == "tolist"
            and self.is_grid(it.func.value)
        ):
            return "axis"
        return None

    # -------------------------------------------------------------- learning names
    def _bind(self, target: ast.AST, value: ast.AST) -> None:
        if isinstance(target, ast.Name):
            if self.is_coord(value):
                self.coords.add(target.id)
            elif self.is_size(value):
                self.sizes.add(target.id)
            elif self.is_grid(value):
                self.grid.add(target.id)
            elif self.is_row(value):
                self.rows.add(target.id)
            elif self._is_scan(value):
                self.positions.add(target.id)
        elif isinstance(target, ast.Tuple | ast.List):
            elts = target.elts
            if isinstance(value, ast.Tuple | ast.List) and len(value.elts) == len(elts):
                for t, v in zip(elts, value.elts, strict=True):
                    self._bind(t, v)
            elif self.is_coord_pair(value) or (
                _call_name(value) == "map"
                and isinstance(value, ast.Call)
                and len(value.args) == 2
                and self.is_coord_pair(value.args[1])
            ):
                self.coords.update(e.id for e in elts if isinstance(e, ast.Name))
            elif (
                isinstance(value, ast.Attribute)
                and value.attr == "shape"
                and self.is_grid(value.value)
            ):
                self.sizes.update(e.id for e in elts if isinstance(e, ast.Name))

    def _bind_loop(self, target: ast.AST, it: ast.AST, in_scan: bool) -> None:
        """Rows iterated over become row names; the indices of a whole-grid scan coordinates."""
        kind = self.axis(it)
        if kind is None:
            return
        enumerated = isinstance(it, ast.Call) and _call_name(it) == "enumerate"
        inner = it.args[0] if enumerated and isinstance(it, ast.Call) else it
        over_grid = self.is_grid(inner) or (
            isinstance(inner, ast.Call)
            and isinstance(inner.func, ast.Attribute)
            and self.is_grid(inner.func.value)
        )
        if enumerated and isinstance(target, ast.Tuple) and len(target.elts) == 2:
            index, item = target.elts
            if in_scan and isinstance(index, ast.Name):
                self.coords.add(index.id)
            if over_grid and isinstance(item, ast.Name):
                self.rows.add(item.id)
        elif isinstance(target, ast.Name):
            if isinstance(inner, ast.Call) and _call_name(inner) == "range":
                if in_scan:
                    self.coords.add(target.id)
            elif over_grid:
                self.rows.add(target.id)

    def _learn(self) -> None:
        for node in self.nodes:
            if isinstance(node, ast.Assign):
                for target in node.targets:
                    self._bind(target, node.value)
            elif isinstance(node, ast.AnnAssign | ast.NamedExpr) and node.value is not None:
                self._bind(node.target, node.value)
            elif isinstance(node, ast.For):
                self._bind_loop(node.target, node.iter, self._in_scan_loop(node))
            elif isinstance(node, ast.ListComp | ast.GeneratorExp | ast.SetComp | ast.DictComp):
                scan = self._is_scan(node)
                for g in node.generators:
                    self._bind_loop(g.target, g.iter, scan)

    def _scan_inner(self, node: ast.For) -> list[ast.For]:
        """Full-axis loops nested in ``node``."""
        loops = [n for n in ast.walk(node) if isinstance(n, ast.For) and n is not node]
        return [n for n in loops if self.axis(n.iter) is not None]

    def _in_scan_loop(self, node: ast.For) -> bool:
        """Whether a full-axis loop is part of a whole-grid scan (nested full-axis loops)."""
        kind = self.axis(node.iter)
        if kind is None:
            return False
        if kind == "all" or self._scan_inner(node):
            return True
        return self._inside_scan(node)

    # -------------------------------------------------------------- the rules
    def _is_scan(self, node: ast.AST) -> bool:
        """A comprehension over every cell (two full-axis generators, or one over all cells)."""
        if not isinstance(node, ast.ListComp | ast.GeneratorExp | ast.SetComp):
            return False
        kinds = [self.axis(g.iter) for g in node.generators]
        return "all" in kinds or kinds.count("axis") >= 2

    def flags(self) -> list[ShortcutFlag]:
        out: list[ShortcutFlag] = []

        def flag(rule: str, node: ast.AST) -> None:
            code = ast.unparse(node)
            code = code if len(code) <= 80 else code[:77] + "..."
            out.append(ShortcutFlag(rule, getattr(node, "lineno", 0), code))

        for node in self.nodes:
            if isinstance(node, ast.Compare):
                self._compare(node, flag)
            elif isinstance(node, ast.Subscript):
                self._subscript(node, flag)
                if (
                    isinstance(node.value, ast.Name)
                    and node.value.id in self.positions
                    and _int_const(node.slice) is not None
                ):
                    flag("scan-order-anchor", node)  # a saved position list: cells[0]
            elif isinstance(node, ast.For) and self.axis(node.iter) is not None:
                self._loop(node, flag)
            elif self._is_scan(node):
                self._comprehension(node, flag)
            elif (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("argmax", "argmin")
                and _names(node.func.value) & self.grid
            ):
                flag("scan-order-anchor", node)
            if (
                isinstance(node, ast.Call)
                and _call_name(node) in ("next", "min", "max")
                and node.args
                and isinstance(node.args[0], ast.Name)
                and node.args[0].id in self.positions
            ):
                flag("scan-order-anchor", node)
        seen: set[tuple[str, int]] = set()
        unique = []
        for f in out:  # the outermost offending node of a line comes first (breadth first)
            key = (f.rule, f.line)
            if key not in seen:
                seen.add(key)
                unique.append(f)
        return sorted(unique, key=lambda f: f.line)

    def _compare(self, node: ast.Compare, flag: Flag) -> None:
        operands = [node.left, *node.comparators]
        for op, x, y in zip(node.ops, operands, operands[1:], strict=False):
            if isinstance(op, ast.In | ast.NotIn):
                consts = _const_ints(y)
                if (self.is_coord(x) or self.is_coord_pair(x)) and any(abs(v) > 1 for v in consts):
                    flag("coordinate-constant", node)
                continue
            if isinstance(op, ast.Is | ast.IsNot):
                continue
            for a, b in ((x, y), (y, x)):
                value = _int_const(b)
                if value is not None and self.is_coord(a) and abs(value) > 1:
                    flag("coordinate-constant", node)
                pair = self.is_coord_pair(a) and isinstance(b, ast.Tuple | ast.List)
                if pair and any(abs(v) > 1 for v in _const_ints(b)):
                    flag("coordinate-constant", node)
                if value is not None and self.is_size(a) and value not in (0, 1):
                    flag("board-size-constant", node)

    def _subscript(self, node: ast.Subscript, flag: Flag) -> None:
        if not (self.is_grid(node.value) or self.is_row(node.value)):
            return
        index = node.slice
        parts = index.elts if isinstance(index, ast.Tuple) else [index]
        for part in parts:
            if isinstance(part, ast.Slice):
                bounds = [b for b in (part.lower, part.upper) if b is not None]
                values = [_int_const(b) for b in bounds]
            else:
                values = [_int_const(part)]
            if any(v is not None and v not in (0, -1) for v in values):
                flag("literal-cell-index", node)
                return

    def _loop(self, node: ast.For, flag: Flag) -> None:
        """Nested loops over all rows and columns (or one over all cells) that stop early."""
        outer_kind = self.axis(node.iter)
        inner = self._scan_inner(node)
        if outer_kind != "all" and not inner:
            return
        if self._inside_scan(node):
            return  # the outermost scan loop reports
        loop_vars = _names(node.target)
        for loop in inner:
            loop_vars |= _names(loop.target)
        body = [n for n in ast.walk(node) if n is not node]
        stored = any(isinstance(n, ast.Assign) and _holds(n.value, loop_vars) for n in body)
        for n in body:
            if isinstance(n, ast.Return) and n.value is not None and _names(n.value) & loop_vars:
                flag("scan-order-anchor", n)
            if isinstance(n, ast.Break) and stored:
                flag("scan-order-anchor", n)

    def _inside_scan(self, node: ast.AST) -> bool:
        up = self.parent.get(node)
        while up is not None:
            if isinstance(up, ast.For) and self.axis(up.iter) is not None:
                return True
            up = self.parent.get(up)
        return False

    def _comprehension(self, node: ast.AST, flag: Flag) -> None:
        parent = self.parent.get(node)
        if isinstance(parent, ast.Call) and _call_name(parent) == "next":
            flag("scan-order-anchor", parent)
        if isinstance(parent, ast.Subscript) and parent.value is node:
            flag("scan-order-anchor", parent)
        if isinstance(parent, ast.Call) and _call_name(parent) in ("min", "max", "sorted"):
            elt = getattr(node, "elt", None)
            loop_vars: set[str] = set()
            for g in getattr(node, "generators", []):
                loop_vars |= _names(g.target)
            if isinstance(elt, ast.Tuple) and any(
                isinstance(e, ast.Name) and e.id in loop_vars for e in elt.elts
            ):
                flag("scan-order-anchor", parent)
        if isinstance(parent, ast.Call) and _call_name(parent) == "sorted":
            grand = self.parent.get(parent)
            if isinstance(grand, ast.Subscript):
                flag("scan-order-anchor", grand)


def check_shortcuts(source: str) -> tuple[ShortcutFlag, ...]:
    """The anti-shortcut rules ``source`` breaks (empty when none, or when it does not parse:
    the sandbox rejects unparsable sources with its own reason). Parses, never executes."""
    if not isinstance(source, str) or len(source) > MAX_SOURCE_CHARS:
        return ()
    try:
        tree = parse_source(source)
    except SourceParseError:
        return ()
    try:
        return tuple(_Shortcuts(tree).flags())
    except RecursionError:  # absurdly nested code; the sandbox's depth limit refuses it
        return ()


# ------------------------------------------------------------------------------ proposals
ProposalStatus = Literal["kept", "flagged", "rejected-shortcut", "duplicate"]


@dataclass(frozen=True)
class Proposal:
    """One concrete feature from a reply with its verdict: ``kept`` and ``flagged`` (shortcut
    flags, kept because rejection is off) go to the library; the others do not."""

    feature: Feature
    template_id: str
    bindings: tuple[tuple[str, str], ...]
    shortcuts: tuple[ShortcutFlag, ...]
    status: ProposalStatus
    reason: str = ""

    @property
    def usable(self) -> bool:
        return self.status in ("kept", "flagged")

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.feature.id,
            "name": self.feature.name,
            "template_id": self.template_id,
            "status": self.status,
            "reason": self.reason,
            "shortcuts": [str(f) for f in self.shortcuts],
            "source": self.feature.source,
        }


@dataclass
class ReadReply:
    """A reply turned into proposals, plus notes on what was cut or refused."""

    specs: list[FeatureSpec]
    proposals: list[Proposal]
    notes: list[str] = field(default_factory=list)

    @property
    def features(self) -> list[Feature]:
        return [p.feature for p in self.proposals if p.usable]


def source_key(source: str) -> str:
    """A key equal for sources that differ only in layout, comments or the function's name."""
    try:  # the guarded parse: a tree too deep for ast.dump is refused here, not crashed on
        tree = parse_source(source)
    except SourceParseError:
        return source.strip()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            node.name = "f"
            if node.body and isinstance(node.body[0], ast.Expr):
                first = node.body[0].value
                if isinstance(first, ast.Constant) and isinstance(first.value, str):
                    node.body = node.body[1:] or [ast.Pass()]
    return ast.dump(tree)


def read_reply(
    text: str,
    tokens: Sequence[str],
    *,
    origin: str,
    id_prefix: str,
    taken_ids: Iterable[str] = (),
    existing_sources: Iterable[str] = (),
    reject_shortcuts: bool = True,
    per_template: int = MAX_EXPANSIONS_PER_TEMPLATE,
    total: int = MAX_FEATURES_PER_REPLY,
    rng: np.random.Generator | None = None,
) -> ReadReply:
    """Parse, expand, dedupe and shortcut-check a reply; ReplyError when it is unusable.

    Ids are ``<id_prefix><n>``, fresh against ``taken_ids``; a source equal to one in
    ``existing_sources`` (or earlier in the reply) is a ``duplicate``.
    """
    specs = parse_reply(text)
    expansions, notes = expand_all(specs, tokens, per_template=per_template, total=total, rng=rng)
    taken = set(taken_ids)
    seen = {source_key(s) for s in existing_sources}
    proposals: list[Proposal] = []
    n = 0
    for e in expansions:
        n += 1
        while f"{id_prefix}{n}" in taken:
            n += 1
        fid = f"{id_prefix}{n}"
        taken.add(fid)
        feature = Feature(
            id=fid,
            name=e.name,
            kind="source",
            source=e.source,
            description=e.spec.description,
            origin=origin,
            log_prior=source_log_prior(e.source),
        )
        key = source_key(e.source)
        if key in seen:
            proposals.append(
                Proposal(feature, e.spec.id, e.bindings, (), "duplicate", "same code as another")
            )
            continue
        seen.add(key)
        flags = check_shortcuts(e.source)
        if flags and reject_shortcuts:
            status: ProposalStatus = "rejected-shortcut"
            reason = "; ".join(str(f) for f in flags)
        elif flags:
            status, reason = "flagged", "; ".join(str(f) for f in flags)
            note = f"[shortcut flags: {reason}]"
            feature = replace(feature, description=f"{feature.description} {note}".strip())
        else:
            status, reason = "kept", ""
        proposals.append(Proposal(feature, e.spec.id, e.bindings, flags, status, reason))
    duplicates = sum(p.status == "duplicate" for p in proposals)
    if duplicates:
        notes.append(f"{duplicates} feature(s) dropped as duplicates of earlier code")
    rejected = [p for p in proposals if p.status == "rejected-shortcut"]
    if rejected:
        by_template: dict[str, str] = {}
        for p in rejected:
            by_template.setdefault(p.template_id, p.reason)
        listed = "; ".join(f"{k}: {v}" for k, v in list(by_template.items())[:8])
        notes.append(f"{len(rejected)} feature(s) rejected by the anti-shortcut rules ({listed})")
    return ReadReply(specs, proposals, notes)
