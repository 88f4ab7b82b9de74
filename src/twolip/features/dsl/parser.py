"""Parsing canonical DSL program text back into a :class:`Program`, without evaluating it."""

from __future__ import annotations

import ast
from collections.abc import Sequence

from twolip.errors import FeatureFileError
from twolip.features.dsl.grammar import log_prior_of
from twolip.features.dsl.syntax import (
    AnyMirror,
    AnyRotation,
    AnySymmetry,
    AtActionCell,
    AtCellWithValue,
    BaseRoot,
    Both,
    CellIsValue,
    Condition,
    CountAlong,
    CountAround,
    Direction,
    EvenCount,
    GroupElement,
    LocalProgram,
    NearestOf,
    Pattern,
    Plain,
    Program,
    Root,
    Scanning,
    Shifted,
    Symmetric,
    Value,
    format_tree,
    format_value,
    reach,
    symmetric_images,
    symmetric_name,
    value_list,
    values_of,
    variants,
)

CONDITIONS = (
    "cell_is_value",
    "scanning",
    "around",
    "beside",
    "nearest",
    "even_count",
    "along",
    "even_along",
)
"""What a local program may test at its cell."""
MAX_STEP = 64
"""Largest direction component accepted by the parser (grids are at most 64 wide)."""
MAX_REACH = 64
"""Largest total displacement of a program (:func:`~twolip.features.dsl.syntax.reach`): the
evaluator pads every plane by it, so 60 nested scans of 64 would ask for gigabytes."""


class _Parser:
    def __init__(
        self, text: str, values: tuple[Value, ...], group: Sequence[GroupElement] = ()
    ) -> None:
        self.text = text
        self.values = values
        self.group = tuple(group)

    def error(self, why: str) -> FeatureFileError:
        shown = repr(self.text)
        if len(shown) > 200:  # a 3 MB program is not repeated whole in its error
            shown = f"{shown[:200]}... ({len(self.text)} characters)"
        return FeatureFileError(f"bad DSL program {shown}: {why}")

    def call(self, node: ast.expr, names: tuple[str, ...]) -> tuple[str, list[ast.expr]]:
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
            raise self.error(f"expected a call to one of {', '.join(names)}")
        name = node.func.id
        if name not in names:
            raise self.error(f"{name!r} is not allowed here; expected one of {', '.join(names)}")
        if node.keywords:
            raise self.error(f"{name} takes positional arguments only")
        arity = {
            "at_cell_with_value": 2,
            "at_action_cell": 1,
            "any_rotation": 1,
            "any_mirror": 1,
            "any_symmetry": 1,
            "both": 2,
            "shifted": 2,
            "cell_is_value": 1,
            "around": 2,
            "beside": 2,
            "pattern": len(node.args) if 2 <= len(node.args) <= 3 else 2,
            "nearest": 2,
            "even_count": 1,
            "even_along": 2,
        }
        want = arity.get(name, 3)
        if len(node.args) != want:
            raise self.error(f"{name} takes {want} argument(s), got {len(node.args)}")
        return name, list(node.args)

    def root(self, node: ast.expr) -> Root:
        names = (
            "at_action_cell",
            "at_cell_with_value",
            "both",
            "pattern",
            "any_rotation",
            "any_mirror",
            "any_symmetry",
        )
        name, args = self.call(node, names)
        if name in ("any_rotation", "any_mirror", "any_symmetry"):
            inner = self.plain(args[0])
            tree: Symmetric
            if name == "any_symmetry":
                tree = AnySymmetry(inner, symmetric_images(inner, self.group))
                if not self.group:  # read without its game (a name, a check): images unknown
                    return tree
            else:
                tree = AnyRotation(inner) if name == "any_rotation" else AnyMirror(inner)
            why = _unchanged(tree)
            if why:
                raise self.error(why)
            return tree
        return self.plain(node)

    def plain(self, node: ast.expr) -> Plain:
        name, args = self.call(node, ("at_action_cell", "at_cell_with_value", "both", "pattern"))
        if name == "pattern":
            return Pattern(tuple(self.base(a) for a in args))
        if name == "both":
            second, negated = args[1], False
            if isinstance(second, ast.UnaryOp) and isinstance(second.op, ast.Not):
                second, negated = second.operand, True
            return Both(self.base(args[0]), self.base(second), negated)
        return self.base(node)

    def base(self, node: ast.expr) -> BaseRoot:
        name, args = self.call(node, ("at_action_cell", "at_cell_with_value"))
        if name == "at_action_cell":
            return AtActionCell(self.local(args[0]))
        return AtCellWithValue(self.value(args[0]), self.local(args[1]))

    def local(self, node: ast.expr) -> LocalProgram:
        name, args = self.call(node, ("shifted", *CONDITIONS))
        if name == "shifted":
            return Shifted(self.direction(args[0]), self.condition(args[1]))
        return self.condition(node)

    def condition(self, node: ast.expr) -> Condition:
        name, args = self.call(node, CONDITIONS)
        if name == "cell_is_value":
            return CellIsValue(self.value(args[0]))
        if name == "around":
            count = self.integer(args[1])
            if not 0 <= count <= 8:
                raise self.error(f"around counts 0 to 8 of the eight neighbours, got {count}")
            return CountAround(self.value(args[0]), count)
        if name == "beside":
            count = self.integer(args[1])
            if not 0 <= count <= 4:
                raise self.error(f"beside counts 0 to 4 of the four side neighbours, got {count}")
            return CountAround(self.value(args[0]), count, beside=True)
        if name == "nearest":
            return NearestOf(self.token(args[0]), self.token(args[1]))
        if name == "even_count":
            return EvenCount(self.token(args[0]))
        if name == "along":
            count = self.integer(args[2])
            if not 0 <= count <= 8:
                raise self.error(f"along counts 0 to 8 cells of a line, got {count}")
            return CountAlong(self.direction(args[0]), self.token(args[1]), count)
        if name == "even_along":
            return CountAlong(self.direction(args[0]), self.token(args[1]), None)
        return Scanning(self.direction(args[0]), self.local(args[1]), self.local(args[2]))

    def token(self, node: ast.expr) -> str:
        value = self.value(node)
        if value is None:
            raise self.error("expected a token here, not None (off the grid)")
        return value

    def value(self, node: ast.expr) -> Value:
        if (
            isinstance(node, ast.Constant)
            and (node.value is None or isinstance(node.value, str))
            and node.value in self.values
        ):
            value: Value = node.value
            return value
        shown = ast.unparse(node)
        allowed = ", ".join(format_value(v) for v in self.values)
        raise self.error(f"unknown value {shown}; expected one of {allowed}")

    def integer(self, node: ast.expr) -> int:
        sign = 1
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            sign = -1 if isinstance(node.op, ast.USub) else 1
            node = node.operand
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, int)
            and not isinstance(node.value, bool)
        ):
            return sign * node.value
        raise self.error(
            f"expected an integer (a count or a direction component), got {ast.unparse(node)}"
        )

    def direction(self, node: ast.expr) -> Direction:
        if not (isinstance(node, ast.Tuple) and len(node.elts) == 2):
            raise self.error(f"expected a direction (row, col), got {ast.unparse(node)}")
        d = (self.integer(node.elts[0]), self.integer(node.elts[1]))
        if d == (0, 0) or max(abs(d[0]), abs(d[1])) > MAX_STEP:
            raise self.error(f"direction {d} must be nonzero with components within ±{MAX_STEP}")
        return d


def _unchanged(tree: Symmetric) -> str | None:
    """Why ``tree`` is refused (its program is its own turns or mirror image), or None."""
    if len(variants(tree)) > 1:
        return None
    if isinstance(tree, AnySymmetry):
        return (
            f"any_symmetry needs a program that the game's declared symmetries move; "
            f"{format_tree(tree.program)} is the same under all of them (or the game declares none)"
        )
    kind = "direction to turn" if isinstance(tree, AnyRotation) else "left or right to mirror"
    return (
        f"{symmetric_name(tree)} needs a program with a {kind}; "
        f"{format_tree(tree.program)} is the same either way"
    )


def program_from_tree(tree: Root, tokens: Sequence[str]) -> Program:
    """The :class:`Program` of a hand-built syntax tree (its text and prior computed)."""
    values = value_list(tokens)
    bad = [v for v in values_of(tree) if v not in values]
    if bad:
        raise FeatureFileError(f"value {bad[0]!r} is not one of the tokens {', '.join(tokens)}")
    why = _unchanged(tree) if isinstance(tree, AnyRotation | AnyMirror | AnySymmetry) else None
    if why:
        raise FeatureFileError(f"{format_tree(tree)}: {why}")
    return Program(format_tree(tree), log_prior_of(tree, values), tree)


def parse_program(text: str, tokens: Sequence[str], group: Sequence[GroupElement] = ()) -> Program:
    """Parse canonical program text (the inverse of :attr:`Program.text`); never evaluates it.
    ``group`` is the game's symmetry group (:attr:`twolip.games.Game.symmetry_group`), which
    ``any_symmetry`` reads; without it (to name or check a program, not to evaluate it) that
    node keeps only its own program.

    Raises :class:`FeatureFileError` on text outside the grammar or a value not in ``tokens``.
    """
    values = value_list(tokens)
    if not isinstance(text, str):
        raise FeatureFileError(f"bad DSL program {text!r}: expected a string")
    parser = _Parser(text, values, group)
    try:
        expr = ast.parse(text.strip(), mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise parser.error(f"not a valid expression ({type(exc).__name__})") from None
    try:
        tree = parser.root(expr)
        far = reach(tree)
    except RecursionError:
        raise parser.error("nested too deeply") from None
    if far > MAX_REACH:
        raise parser.error(
            f"its shifts and scans add up to {far} cells, more than {MAX_REACH} (the largest "
            "board side); expected a program that looks near its cell (every plane it is "
            "evaluated on is padded by that many cells)"
        )
    return Program(format_tree(tree), log_prior_of(tree, values), tree)
