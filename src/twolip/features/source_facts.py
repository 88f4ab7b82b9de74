"""Facts about a feature's source, read from its syntax tree (nothing is executed).

Which names hold the grid, its rows, clicked coordinates, board sizes or grid-wide counts,
learned in a few passes over assignments and loops, and which loops scan the whole grid. The
constant rules (:mod:`twolip.features.shortcuts`) and the scan-order rewrite
(:mod:`twolip.features.scan_order`) both read them.
"""

from __future__ import annotations

import ast

from twolip.errors import SourceParseError
from twolip.features.source_parse import parse_source


def parse_feature(source: str) -> ast.Module | None:
    """The parsed source (the guarded parse), or None when it cannot be parsed safely (the
    sandbox reports why)."""
    try:
        return parse_source(source)
    except SourceParseError:
        return None


# ------------------------------------------------------------------------------ AST helpers
def int_const(node: ast.AST) -> int | None:
    """The value of an integer literal (``3``, ``-2``), else None."""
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


def number_const(node: ast.AST) -> int | None:
    """A number written as a literal of any kind: ``9``, ``9.0``, ``'9'``, ``-2`` (a whole number
    only, else None), so that a count or size compared as a float or a string is still seen."""
    value = int_const(node)
    if value is not None:
        return value
    if isinstance(node, ast.Constant) and type(node.value) is float:
        return int(node.value) if node.value.is_integer() else None
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        text = node.value.strip()
        if text.lstrip("-").isdigit() and len(text) <= 12:
            return int(text)
    return None


def number_consts(node: ast.AST) -> list[int]:
    """Numbers (see :func:`number_const`) in a literal container, or :func:`const_ints`'s."""
    value = number_const(node)
    if value is not None:
        return [value]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        elements = [number_consts(e) for e in node.elts]
        if any(not e for e in elements):
            return []
        return [v for e in elements for v in e]
    return const_ints(node)


CONVERSIONS = ("int", "float", "str", "round", "abs")
"""Calls that turn a number into another spelling of itself (what a fingerprint hides behind)."""


def unwrap_conversions(node: ast.AST) -> ast.AST:
    """``node`` without the conversions wrapped around it: ``str(int(n))`` is ``n``."""
    while (
        isinstance(node, ast.Call)
        and call_name(node) in CONVERSIONS
        and len(node.args) == 1
        and not node.keywords
    ):
        node = node.args[0]
    if (  # n.item(), n.tolist() on a numpy number
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in ("item", "tolist")
        and not node.args
    ):
        return unwrap_conversions(node.func.value)
    return node


def const_ints(node: ast.AST) -> list[int]:
    """Integer literals in a literal container (nested tuples/lists/sets) or range(...) call."""
    value = int_const(node)
    if value is not None:
        return [value]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        elements = [const_ints(e) for e in node.elts]
        if any(not e for e in elements):
            return []
        return [v for e in elements for v in e]
    if isinstance(node, ast.Call) and call_name(node) == "range" and node.args:
        values = [int_const(a) for a in node.args]
        if all(v is not None for v in values):
            return [v for v in values if v is not None]
    return []


def call_name(node: ast.AST) -> str | None:
    """``f`` for a call ``f(...)`` of a plain name."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        return node.func.id
    return None


def names_in(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def str_literals(node: ast.AST) -> int:
    """How many string literals a literal container holds (0 when it is not one)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return 1
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return sum(str_literals(e) for e in node.elts)
    return 0


COMPREHENSIONS = (ast.ListComp, ast.GeneratorExp, ast.SetComp, ast.DictComp)


class SourceFacts:
    """What the names of a source hold (grid, rows, coordinates, sizes, counts), learned in a
    few passes over its assignments and loops, and which loops scan the whole grid."""

    def __init__(self, tree: ast.Module) -> None:
        self.tree = tree
        fn = next((n for n in tree.body if isinstance(n, ast.FunctionDef)), None)
        params = [p.arg for p in (fn.args.posonlyargs + fn.args.args)] if fn else []
        self.function = fn
        self.grid = {params[0] if params else "s"}
        self.action = {params[1] if len(params) > 1 else "a"}
        self.coords: set[str] = set()
        self.sizes: set[str] = set()
        self.rows: set[str] = set()
        self.counts: set[str] = set()
        self.clicked: set[str] = set()
        """Names holding one of the click's own coordinates (``r, c = a``, ``r = a[0]``)."""
        self.shapes: set[str] = set()
        """Names holding the board's shape as a pair (``shape = s.shape``)."""
        self.nodes = list(ast.walk(tree))
        self.parent: dict[ast.AST, ast.AST] = {}
        for node in self.nodes:
            for child in ast.iter_child_nodes(node):
                self.parent[child] = node
        for _ in range(6):  # names flow through a few assignments at most
            before = self._sizes()
            self._learn()
            if before == self._sizes():
                break

    def _sizes(self) -> tuple[int, ...]:
        return tuple(
            len(x)
            for x in (
                self.coords,
                self.sizes,
                self.rows,
                self.grid,
                self.counts,
                self.clicked,
                self.shapes,
            )
        )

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
                and int_const(node.slice) in (0, 1)
            )
        if call_name(node) == "int" and isinstance(node, ast.Call) and len(node.args) == 1:
            return self.is_coord(node.args[0])
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add | ast.Sub):
            return (self.is_coord(node.left) and int_const(node.right) is not None) or (
                int_const(node.left) is not None and self.is_coord(node.right)
            )
        return False

    def is_click_coord(self, node: ast.AST) -> bool:
        """One of the click's own coordinates: ``a[0]``, ``a[1]``, a name unpacked from ``a``."""
        node = unwrap_conversions(node)
        if isinstance(node, ast.Name):
            return node.id in self.clicked
        return (
            isinstance(node, ast.Subscript)
            and isinstance(node.value, ast.Name)
            and node.value.id in self.action
            and int_const(node.slice) in (0, 1)
        )

    def is_click_arithmetic(self, node: ast.AST) -> bool:
        """Arithmetic on the click's coordinates with nothing but board sizes and constants
        (``r * len(s[0]) + c``, ``r - c``, ``min(r, c, h - 1 - r)``, ``r % 3``): a number that
        names the clicked cell's place on the board, not a relation to another cell."""
        if not isinstance(node, ast.BinOp | ast.UnaryOp | ast.Call):
            return False
        leaves: list[ast.AST] = []
        if not self._arithmetic_leaves(node, leaves):
            return False
        return any(self.is_click_coord(leaf) for leaf in leaves)

    def _arithmetic_leaves(self, node: ast.AST, leaves: list[ast.AST]) -> bool:
        if isinstance(node, ast.BinOp):
            return self._arithmetic_leaves(node.left, leaves) and self._arithmetic_leaves(
                node.right, leaves
            )
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            return self._arithmetic_leaves(node.operand, leaves)
        if (
            isinstance(node, ast.Call)
            and call_name(node) in ("abs", "min", "max", "int", "round", "float")
            and node.args
            and not node.keywords
            and not (call_name(node) in ("min", "max") and len(node.args) == 1)
        ):
            return all(self._arithmetic_leaves(arg, leaves) for arg in node.args)
        if self.is_click_coord(node) or self.is_size(node) or self.is_area(node):
            leaves.append(node)
            return True
        return int_const(node) is not None or (
            isinstance(node, ast.Constant) and type(node.value) is float
        )

    def is_shape(self, node: ast.AST) -> bool:
        """The board's shape as a pair: ``s.shape``, ``tuple(s.shape)``, ``(len(s), len(s[0]))``,
        a name holding one."""
        if isinstance(node, ast.Name):
            return node.id in self.shapes
        if isinstance(node, ast.Attribute):
            return node.attr == "shape" and self.is_grid(node.value)
        if isinstance(node, ast.Call) and call_name(node) in ("tuple", "list") and node.args:
            return self.is_shape(node.args[0])
        if isinstance(node, ast.Tuple | ast.List) and len(node.elts) == 2:
            return all(self.is_size(e) for e in node.elts)
        return False

    def is_coord_pair(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.action
        if isinstance(node, ast.Call) and call_name(node) in ("tuple", "list") and node.args:
            return self.is_coord_pair(node.args[0])
        if isinstance(node, ast.Tuple | ast.List) and len(node.elts) == 2:
            return all(self.is_coord(e) for e in node.elts)
        return False

    def is_size(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.sizes
        if isinstance(node, ast.Call) and call_name(node) in ("len", "int") and node.args:
            arg = node.args[0]
            if call_name(node) == "int":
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
            return (self.is_size(node.left) and int_const(node.right) is not None) or (
                int_const(node.left) is not None and self.is_size(node.right)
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

    def is_board(self, node: ast.AST) -> bool:
        """The grid, a row, or a list/tuple/str/joined string or ``tolist()`` made from them."""
        if self.is_grid(node) or self.is_row(node):
            return True
        if isinstance(node, ast.Call):
            if call_name(node) in ("list", "tuple", "str") and len(node.args) == 1:
                return self.is_board(node.args[0])
            func = node.func
            if isinstance(func, ast.Attribute) and func.attr in ("tolist", "flatten", "ravel"):
                return self.is_board(func.value)
            if isinstance(func, ast.Attribute) and func.attr == "join" and node.args:
                return self.is_board(node.args[0])
        return False

    def axis(self, it: ast.AST) -> str | None:
        """ "axis" for an iterable over a whole row or column, "all" for one over every cell."""
        if isinstance(it, ast.Call) and call_name(it) == "range":
            args = it.args
            if len(args) == 3:  # range(len(s) - 1, -1, -1): the whole axis backwards
                return "axis" if self.is_size(args[0]) and int_const(args[1]) == -1 else None
            stop = args[0] if len(args) == 1 else args[1] if len(args) == 2 else None
            if stop is None or (len(args) == 2 and int_const(args[0]) != 0):
                return None
            if self.is_area(stop):
                return "all"
            return "axis" if self.is_size(stop) else None
        if isinstance(it, ast.Call) and call_name(it) in ("enumerate", "list") and it.args:
            return self.axis(it.args[0])
        if self.is_grid(it) or self.is_row(it):
            return "axis"
        if isinstance(it, ast.Call) and isinstance(it.func, ast.Attribute):
            if it.func.attr == "tolist" and self.is_grid(it.func.value):
                return "axis"
            if it.func.attr in ("flatten", "ravel") and self.is_grid(it.func.value):
                return "all"
        return None

    def is_count(self, node: ast.AST) -> bool:
        """A number of cells over the whole grid: sum/len of a scan, a counter, (s == t).sum(),
        any of them wrapped in conversions (``str(n)``, ``float(n)``, ``n.item()``)."""
        node = unwrap_conversions(node)
        if isinstance(node, ast.Name):
            return node.id in self.counts
        if isinstance(node, ast.Call) and call_name(node) in ("sum", "len") and node.args:
            return self.is_scan(node.args[0])
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            target = node.func.value
            if node.func.attr == "sum" and not node.args:
                return bool(names_in(target) & self.grid) and not self.is_row(target)
            if node.func.attr == "count" and isinstance(target, ast.Call):
                return self.axis(target) == "all" or (
                    self.is_board(target) and not self.is_row(target)
                )
        return False

    def is_scan(self, node: ast.AST) -> bool:
        """A comprehension over every cell (two full-axis generators, or one over all cells)."""
        if not isinstance(node, COMPREHENSIONS):
            return False
        kinds = [self.axis(g.iter) for g in node.generators]
        return "all" in kinds or kinds.count("axis") >= 2

    def loop_nodes(self) -> list[tuple[ast.AST, ast.AST]]:
        """(owner, iterable) of every full-axis loop: ``for`` statements and generators."""
        out: list[tuple[ast.AST, ast.AST]] = []
        for node in self.nodes:
            if isinstance(node, ast.For) and self.axis(node.iter) is not None:
                out.append((node, node.iter))
            elif isinstance(node, COMPREHENSIONS):
                out.extend((node, g.iter) for g in node.generators if self.axis(g.iter))
        return out

    def inside(self, node: ast.AST, owner: ast.AST) -> bool:
        up = self.parent.get(node)
        while up is not None:
            if up is owner:
                return True
            up = self.parent.get(up)
        return False

    def scan_owners(self) -> set[int]:
        """ids of the loops (and comprehensions) that belong to a whole-grid scan: over every
        cell, or nested with another full-axis loop."""
        loops = self.loop_nodes()
        owners = {id(o) for o, it in loops if self.axis(it) == "all"}
        for o, _ in loops:
            for p, _ in loops:
                if p is not o and (self.inside(p, o) or self.inside(o, p)):
                    owners.add(id(o))
            if isinstance(o, COMPREHENSIONS) and self.is_scan(o):
                owners.add(id(o))
        return owners

    # -------------------------------------------------------------- learning names
    def _bind(self, target: ast.AST, value: ast.AST) -> None:
        if isinstance(target, ast.Name):
            if self.is_click_coord(value):
                self.clicked.add(target.id)
            if self.is_shape(value):
                self.shapes.add(target.id)
            if self.is_coord(value):
                self.coords.add(target.id)
            elif self.is_size(value):
                self.sizes.add(target.id)
            elif self.is_grid(value):
                self.grid.add(target.id)
            elif self.is_row(value) or (self.is_board(value) and not self.is_grid(value)):
                self.rows.add(target.id)  # a row, or a list/tuple/string copy of one
            elif self.is_count(value):
                self.counts.add(target.id)
        elif isinstance(target, ast.Tuple | ast.List):
            elts = target.elts
            if isinstance(value, ast.Tuple | ast.List) and len(value.elts) == len(elts):
                for t, v in zip(elts, value.elts, strict=True):
                    self._bind(t, v)
            elif self.is_coord_pair(value) or (
                call_name(value) == "map"
                and isinstance(value, ast.Call)
                and len(value.args) == 2
                and self.is_coord_pair(value.args[1])
            ):
                names = [e.id for e in elts if isinstance(e, ast.Name)]
                self.coords.update(names)
                pair = (
                    value.args[1]
                    if isinstance(value, ast.Call) and call_name(value) == "map"
                    else value
                )
                while isinstance(pair, ast.Call) and pair.args:
                    pair = pair.args[0]
                if isinstance(pair, ast.Name) and pair.id in self.action:
                    self.clicked.update(names)
            elif (
                isinstance(value, ast.Attribute)
                and value.attr == "shape"
                and self.is_grid(value.value)
            ):
                self.sizes.update(e.id for e in elts if isinstance(e, ast.Name))

    def _bind_loop(self, target: ast.AST, it: ast.AST, in_scan: bool) -> None:
        """Rows iterated over become row names; the indices of a whole-grid scan coordinates."""
        if self.axis(it) is None:
            return
        enumerated = isinstance(it, ast.Call) and call_name(it) == "enumerate"
        inner = it.args[0] if enumerated and isinstance(it, ast.Call) else it
        over_grid = self.is_grid(inner) or (
            isinstance(inner, ast.Call)
            and isinstance(inner.func, ast.Attribute)
            and inner.func.attr == "tolist"
            and self.is_grid(inner.func.value)
        )
        if enumerated and isinstance(target, ast.Tuple) and len(target.elts) == 2:
            index, item = target.elts
            if in_scan and isinstance(index, ast.Name):
                self.coords.add(index.id)
            if over_grid and isinstance(item, ast.Name):
                self.rows.add(item.id)
        elif isinstance(target, ast.Name):
            if isinstance(inner, ast.Call) and call_name(inner) == "range":
                if in_scan:
                    self.coords.add(target.id)
            elif over_grid:
                self.rows.add(target.id)

    def _learn(self) -> None:
        owners = self.scan_owners()
        for node in self.nodes:
            if isinstance(node, ast.Assign):
                for target in node.targets:
                    self._bind(target, node.value)
            elif isinstance(node, ast.AnnAssign | ast.NamedExpr) and node.value is not None:
                self._bind(node.target, node.value)
            elif isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name):
                if id(self._loop_of(node)) in owners and isinstance(node.op, ast.Add):
                    self.counts.add(node.target.id)  # n += 1 in a whole-grid scan, not a ray
            elif isinstance(node, ast.For):
                self._bind_loop(node.target, node.iter, id(node) in owners)
            elif isinstance(node, COMPREHENSIONS):
                for g in node.generators:
                    self._bind_loop(g.target, g.iter, id(node) in owners)

    def _loop_of(self, node: ast.AST) -> ast.AST | None:
        """The innermost loop around ``node``."""
        up = self.parent.get(node)
        while up is not None and not isinstance(up, ast.For | ast.While):
            up = self.parent.get(up)
        return up

    def in_owner(self, node: ast.AST, owners: set[int]) -> bool:
        """Whether ``node`` lies inside one of the loops whose ids are ``owners``."""
        up = self.parent.get(node)
        while up is not None:
            if id(up) in owners:
                return True
            up = self.parent.get(up)
        return False
