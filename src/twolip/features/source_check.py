"""The static check of untrusted source: what a feature (or a CaP policy) may contain.

It refuses, before anything runs, every construct that could reach the interpreter's internals:
imports, names or attributes with ``__``, any name that is neither a local nor allowlisted (so no
``eval``, ``getattr``, ``open``, ``type``...), any attribute outside the allowlist (so no
``gi_frame``, ``f_back``, ``format``, ``ctypes``...), classes, ``global``, ``yield``, ``async``,
decorators and bare or ``BaseException`` handlers. It is the sandbox's real barrier (see
:mod:`twolip.features.sandbox` for the process limits behind it).
"""

from __future__ import annotations

import ast
import warnings
from dataclasses import dataclass
from functools import lru_cache

from twolip.features.sandbox_worker import (
    HELPERS,
    SAFE_ATTRIBUTES,
    SAFE_BUILTIN_NAMES,
    SAFE_EXCEPTION_NAMES,
)

MAX_SOURCE_CHARS = 20_000
MAX_AST_NODES = 5_000
MAX_AST_DEPTH = 100
"""Nesting beyond this could overflow the C stack of the compiler; real features stay far below."""

FORBIDDEN_NAMES = frozenset((
    "exec", "eval", "compile", "open", "getattr", "setattr", "delattr", "hasattr", "globals",
    "locals", "vars", "dir", "type", "object", "breakpoint", "input", "print", "help",
    "memoryview", "bytearray", "bytes", "classmethod", "staticmethod", "super", "property", "id",
    "hash", "repr", "ascii", "format", "callable", "issubclass", "BaseException", "SystemExit",
    "KeyboardInterrupt", "GeneratorExit",
))  # fmt: skip
"""Names refused with an explicit "forbidden" (any other unknown name is refused too)."""

_ALLOWED_GLOBALS = frozenset(SAFE_BUILTIN_NAMES) | frozenset(SAFE_EXCEPTION_NAMES) | set(HELPERS)

_FORBIDDEN_NODES: dict[type[ast.AST], str] = {
    ast.Import: "import",
    ast.ImportFrom: "import",
    ast.ClassDef: "class definition",
    ast.AsyncFunctionDef: "async",
    ast.AsyncFor: "async",
    ast.AsyncWith: "async",
    ast.Await: "async",
    ast.Global: "global",
    ast.Nonlocal: "nonlocal",
    ast.With: "with",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Match: "match",
    ast.TryStar: "except*",
}


@dataclass(frozen=True)
class SourceCheck:
    """Verdict of the static check; ``function_name`` is the feature's top-level function."""

    ok: bool
    reason: str | None = None
    function_name: str | None = None


# ------------------------------------------------------------------------------ static check
def check_source(source: str, max_chars: int = MAX_SOURCE_CHARS) -> SourceCheck:
    """Decide, without running it, whether ``source`` is a feature the sandbox may execute."""
    return _check(source, max_chars, policy=False)


def check_policy_source(source: str, max_chars: int = MAX_SOURCE_CHARS) -> SourceCheck:
    """Decide, without running it, whether ``source`` is a policy the sandbox may execute.

    The rules are those of :func:`check_source`, except that the one top-level function must be
    ``def policy(s)``: one positional parameter, the grid (see :meth:`FeatureSandbox.call_policy`).
    """
    return _check(source, max_chars, policy=True)


def _check(source: str, max_chars: int, *, policy: bool) -> SourceCheck:
    if not isinstance(source, str):
        return SourceCheck(False, f"source must be a str, got {type(source).__name__}")
    if len(source) > max_chars:
        return SourceCheck(False, f"too long: {len(source)} characters, the limit is {max_chars}")
    with warnings.catch_warnings():  # e.g. SyntaxWarning for `x is 1`: not our business
        warnings.simplefilter("ignore")
        return _check_cached(source, policy)


@lru_cache(maxsize=4096)
def _check_cached(source: str, policy: bool = False) -> SourceCheck:
    filename = "<policy>" if policy else "<feature>"
    try:
        tree = ast.parse(source, filename, "exec")
    except SyntaxError as exc:
        return SourceCheck(False, f"SyntaxError line {exc.lineno}: {exc.msg}")
    except (ValueError, MemoryError, RecursionError) as exc:
        return SourceCheck(False, f"SyntaxError: {exc}")
    nodes: list[ast.AST] = []
    stack: list[tuple[ast.AST, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        nodes.append(node)
        if len(nodes) > MAX_AST_NODES:
            return SourceCheck(False, f"too large: more than {MAX_AST_NODES} syntax-tree nodes")
        if depth > MAX_AST_DEPTH:
            return SourceCheck(False, f"too deeply nested: more than {MAX_AST_DEPTH} levels")
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    bound = _bound_names(nodes)
    problems = [p for node in nodes for p in _node_problems(node, bound)]
    if problems:
        line, *_, message = min(problems)
        return SourceCheck(False, f"{message} at line {line}")
    body = tree.body
    if body and _is_docstring(body[0]):
        body = body[1:]
    signature = "def policy(s): ..." if policy else "def f(s, a): ..."
    if len(body) != 1 or not isinstance(body[0], ast.FunctionDef):
        kinds = ", ".join(type(stmt).__name__ for stmt in body) or "nothing"
        hint = " (define helper functions inside policy)" if policy else ""
        return SourceCheck(
            False,
            f"expected exactly one top-level function definition `{signature}`, got {kinds}" + hint,
        )
    fn = body[0]
    args = fn.args
    params = args.posonlyargs + args.args
    if policy and fn.name != "policy":
        return SourceCheck(
            False, f"line {fn.lineno}: the function must be named policy, not {fn.name}"
        )
    wanted = 1 if policy else 2
    what = "one positional parameter (s)" if policy else "two positional parameters (s, a)"
    if len(params) != wanted or args.vararg or args.kwarg or args.kwonlyargs or args.defaults:
        return SourceCheck(
            False, f"line {fn.lineno}: {fn.name} must take exactly {what} with no defaults"
        )
    try:
        compile(tree, filename, "exec", dont_inherit=True)
    except SyntaxError as exc:
        return SourceCheck(False, f"SyntaxError line {exc.lineno}: {exc.msg}")
    except (ValueError, MemoryError, RecursionError) as exc:
        return SourceCheck(False, f"does not compile: {exc}")
    return SourceCheck(True, None, fn.name)


def _is_docstring(stmt: ast.stmt) -> bool:
    return (
        isinstance(stmt, ast.Expr)
        and isinstance(stmt.value, ast.Constant)
        and isinstance(stmt.value.value, str)
    )


def _bound_names(nodes: list[ast.AST]) -> frozenset[str]:
    """Every name the source binds anywhere (scopes merged: a miss is a NameError at run time)."""
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Name) and not isinstance(node.ctx, ast.Load):
            names.add(node.id)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, ast.FunctionDef | ast.ExceptHandler) and node.name:
            names.add(node.name)
    return frozenset(names)


def _node_problems(node: ast.AST, bound: frozenset[str]) -> list[tuple[int, int, int, str]]:
    """(line, column, end column, reason) for each rule ``node`` breaks: the first one wins."""
    line = getattr(node, "lineno", 0)
    out: list[tuple[int, str]] = []
    kind = _FORBIDDEN_NODES.get(type(node))
    if kind is not None:
        out.append((line, f"forbidden: {kind}"))
    for ident in _identifiers(node):
        if "__" in ident:
            out.append((line, f"forbidden: name with '__' ({ident!r})"))
    if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load) and "__" not in node.id:
        if node.id in FORBIDDEN_NAMES:
            out.append((line, f"forbidden: name {node.id!r}"))
        elif node.id not in bound and node.id not in _ALLOWED_GLOBALS:
            hint = "only locals, the helpers and the allowed builtins exist"
            out.append((line, f"unknown name {node.id!r} ({hint})"))
    elif isinstance(node, ast.Attribute) and "__" not in node.attr:
        if not isinstance(node.ctx, ast.Load):
            out.append((line, f"forbidden: assigning or deleting attribute {node.attr!r}"))
        elif node.attr not in SAFE_ATTRIBUTES:
            out.append((line, f"forbidden: attribute {node.attr!r} (not in the allowlist)"))
    elif isinstance(node, ast.FunctionDef) and node.decorator_list:
        out.append((line, "forbidden: decorator"))
    elif isinstance(node, ast.ExceptHandler):
        out.extend((line, p) for p in _handler_problems(node))
    col, end = getattr(node, "col_offset", 0), getattr(node, "end_col_offset", 0) or 0
    return [(ln, col, end, reason) for ln, reason in out]


def _identifiers(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Name):
        return [node.id]
    if isinstance(node, ast.Attribute):
        return [node.attr]
    if isinstance(node, ast.arg):
        return [node.arg]
    if isinstance(node, ast.keyword):
        return [node.arg] if node.arg else []
    if isinstance(node, ast.FunctionDef | ast.ExceptHandler):
        return [node.name] if node.name else []
    return []


def _handler_problems(node: ast.ExceptHandler) -> list[str]:
    if node.type is None:
        return ["forbidden: bare except (name the exceptions, e.g. except IndexError)"]
    types = node.type.elts if isinstance(node.type, ast.Tuple) else [node.type]
    for t in types:
        if not (isinstance(t, ast.Name) and t.id in SAFE_EXCEPTION_NAMES):
            shown = t.id if isinstance(t, ast.Name) else type(t).__name__
            return [f"forbidden: except {shown} (catch only {', '.join(SAFE_EXCEPTION_NAMES)})"]
    return []
