"""Anti-shortcut checks for source features (paper Appendix G): what is refused, and why.

A feature may relate cells to each other and to the click; it may not memorize where things
were in the demonstrations. Two kinds of evidence decide:

* **Constants, read from the code** (:func:`check_shortcuts`). A literal cell, a board size, a
  grid-wide count compared with a number fitted to the demonstrations, or a memorized board
  is a shortcut whatever the code around it does, so these rules read the parsed source:
  ``coordinate-constant``, ``literal-cell-index``, ``board-size-constant``,
  ``count-threshold`` and ``memorized-board``.
* **Behaviour, judged by running the code** (:mod:`twolip.features.behaviour`). Whether a scan
  that returns from inside its loop finds *the* object (the faller, the agent: a relation) or
  merely the *first* of several candidates (the first empty cell) cannot be read from its
  spelling: the feature is run with its whole-grid scans visited in the reverse order
  (:mod:`twolip.features.scan_order`), and one whose answer changes is ``scan-order-anchor``.
  Nor can every way of memorizing a board be listed: the feature is run on the demonstrations'
  states moved as the game declares its rule allows (padded, turned, mirrored;
  :mod:`twolip.features.board_moves`), and one whose verdicts do not move with the board is
  ``moved-board``.

Nothing here executes a source; what names hold is read by :mod:`twolip.features.source_facts`.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from dataclasses import dataclass

from twolip.features.source_facts import (
    SourceFacts,
    const_ints,
    int_const,
    number_const,
    number_consts,
    parse_feature,
    str_literals,
)

SHORTCUT_RULES: dict[str, str] = {
    "coordinate-constant": (
        "no comparison of a clicked coordinate (a[0], a[1], names unpacked from a, those plus "
        "or minus a constant, and the row/column indices of a whole-grid scan) with an integer "
        "constant other than -1, 0 or 1, including `in` tests against literal lists or ranges "
        "and (r, c) == (3, 4), or arithmetic on the click alone (r * w + c, r - c, a "
        "distance from the border); compare with the border (0, len(s) - 1) or other cells"
    ),
    "literal-cell-index": (
        "no indexing of the grid or one of its rows with a literal other than 0 or -1 (the "
        "borders): s[3][4], s[r][2], s[2:5] are refused, s[r + 1][c] and s[0] are fine"
    ),
    "board-size-constant": (
        "no comparison of the board size or shape (len(s), len(s[0]), s.shape, h * w, names "
        "holding them) with a constant other than 0 or 1, and no table keyed by them "
        "(table.get(s.shape))"
    ),
    "count-threshold": (
        "no comparison of a count over the whole grid (sum/len of a scan, a counter in a scan, "
        "(s == t).sum(), also inside str() or float()) with a constant other than 0 or 1 (and "
        "2 as `>= 2`, i.e. several): such a number is fitted to the demonstrations' boards; "
        "counts near the click are fine"
    ),
    "memorized-board": (
        "no comparison of the grid, a row, or a list/tuple/string made from them with a "
        "literal board or row (a memorized state)"
    ),
    "scan-order-anchor": (
        "no answer that depends on the order in which a scan over the whole grid visits equal "
        "candidates (the first empty cell, the first of several fire cells, [0] or min/max of "
        "their positions): checked by running the feature with the scan reversed, on the "
        "demonstrations' states and generated ones. Finding an object that occurs at most "
        "once (return from inside the loop is fine), walking a ray from the click, flood fills, "
        "counts and existential checks are relations"
    ),
    "moved-board": (
        "verdicts must move with the board: on a demonstration state padded with the "
        "background (where the rule allows) the verdict at the moved click must not change, "
        "and under the game's turns and mirrors verdicts must not stay on the same cells"
    ),
}
"""Every anti-shortcut rule, stated as it is enforced (and as the prompts show it)."""

BEHAVIOURAL_RULES = ("scan-order-anchor", "moved-board")
"""The rules judged by running the code (:mod:`twolip.features.behaviour`)."""
STATIC_RULES = tuple(r for r in SHORTCUT_RULES if r not in BEHAVIOURAL_RULES)


def shortcut_rules_text(bullet: str = "- ") -> str:
    """The rules as a bullet list for prompts."""
    return "\n".join(f"{bullet}{rule}: {text}" for rule, text in SHORTCUT_RULES.items())


@dataclass(frozen=True)
class ShortcutFlag:
    """One rule a source breaks, where, and the offending code (or the evidence)."""

    rule: str
    line: int
    code: str

    def __str__(self) -> str:
        where = f" at line {self.line}" if self.line else ""
        return f"{self.rule}{where}: `{self.code}`" if self.line else f"{self.rule}: {self.code}"


Flag = Callable[[str, ast.AST], None]


# ------------------------------------------------------------------------------ the rules
def _static_flags(facts: SourceFacts) -> list[ShortcutFlag]:
    out: list[ShortcutFlag] = []

    def flag(rule: str, node: ast.AST) -> None:
        code = ast.unparse(node)
        code = code if len(code) <= 80 else code[:77] + "..."
        out.append(ShortcutFlag(rule, getattr(node, "lineno", 0), code))

    for node in facts.nodes:
        if isinstance(node, ast.Compare):
            _compare(facts, node, flag)
        elif isinstance(node, ast.Subscript):
            _subscript(facts, node, flag)
            if not facts.is_grid(node.value) and facts.is_shape(node.slice):
                flag("board-size-constant", node)  # table[s.shape]: a table of the boards
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "get"
            and node.args
            and (facts.is_shape(node.args[0]) or facts.is_size(node.args[0]))
        ):
            flag("board-size-constant", node)  # table.get(s.shape)
    seen: set[tuple[str, int]] = set()
    unique = []
    for f in out:  # the outermost offending node of a line comes first (breadth first)
        key = (f.rule, f.line)
        if key not in seen:
            seen.add(key)
            unique.append(f)
    return sorted(unique, key=lambda f: f.line)


def _count_ok(value: int, op: ast.cmpop, count_left: bool) -> bool:
    """0 and 1 (none, one); 2 only as "several" (count >= 2, count < 2)."""
    if value in (0, 1):
        return True
    several = (ast.GtE, ast.Lt) if count_left else (ast.LtE, ast.Gt)
    return value == 2 and isinstance(op, several)


def _compare(facts: SourceFacts, node: ast.Compare, flag: Flag) -> None:
    operands = [node.left, *node.comparators]
    for op, x, y in zip(node.ops, operands, operands[1:], strict=False):
        if isinstance(op, ast.In | ast.NotIn):
            consts = const_ints(y)
            coordinate = facts.is_coord(x) or facts.is_coord_pair(x)
            if (coordinate or facts.is_click_arithmetic(x)) and any(abs(v) > 1 for v in consts):
                flag("coordinate-constant", node)
            numbers = number_consts(y)
            sized = facts.is_size(x) or facts.is_area(x) or facts.is_shape(x)
            if sized and any(v not in (0, 1) for v in numbers):
                flag("board-size-constant", node)
            if facts.is_count(x) and any(v not in (0, 1) for v in numbers):
                flag("count-threshold", node)
            if facts.is_board(x) and str_literals(y) >= 2 and isinstance(y, ast.List | ast.Set):
                flag("memorized-board", node)
            continue
        if isinstance(op, ast.Is | ast.IsNot):
            continue
        for a, b, left in ((x, y, True), (y, x, False)):
            number = number_const(b)
            coordinate = facts.is_coord(a) or facts.is_click_arithmetic(a)
            if number is not None and coordinate and abs(number) > 1:
                flag("coordinate-constant", node)
            pair = facts.is_coord_pair(a) and isinstance(b, ast.Tuple | ast.List)
            if pair and any(abs(v) > 1 for v in const_ints(b)):
                flag("coordinate-constant", node)
            sized = facts.is_size(a) or facts.is_area(a)
            if number is not None and sized and number not in (0, 1):
                flag("board-size-constant", node)
            shape = facts.is_shape(a) and isinstance(b, ast.Tuple | ast.List)
            if shape and any(v not in (0, 1) for v in number_consts(b)):
                flag("board-size-constant", node)
            if number is not None and facts.is_count(a) and not _count_ok(number, op, left):
                flag("count-threshold", node)
            literal_board = str_literals(b) >= 2 or (
                isinstance(b, ast.Constant) and isinstance(b.value, str) and len(b.value) > 40
            )
            if facts.is_board(a) and literal_board:
                flag("memorized-board", node)


def _subscript(facts: SourceFacts, node: ast.Subscript, flag: Flag) -> None:
    if not (facts.is_grid(node.value) or facts.is_row(node.value)):
        return
    index = node.slice
    parts = index.elts if isinstance(index, ast.Tuple) else [index]
    for part in parts:
        if isinstance(part, ast.Slice):
            bounds = [b for b in (part.lower, part.upper) if b is not None]
            values = [int_const(b) for b in bounds]
        else:
            values = [int_const(part)]
        if any(v is not None and v not in (0, -1) for v in values):
            flag("literal-cell-index", node)
            return


def check_shortcuts(source: str) -> tuple[ShortcutFlag, ...]:
    """The constant rules (every rule but ``scan-order-anchor``) that ``source`` breaks; empty
    when none, or when it does not parse. Parses, never executes."""
    tree = parse_feature(source)
    if tree is None:
        return ()
    try:
        return tuple(_static_flags(SourceFacts(tree)))
    except RecursionError:  # absurdly nested code; the sandbox's depth limit refuses it
        return ()
