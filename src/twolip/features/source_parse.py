"""One guarded parse of untrusted feature source, shared by every path that reads source.

The library's size prior, the sandbox's static check and the LLM reply reader all parse text
that anyone may have written. ``ast.parse`` alone raises RecursionError or MemoryError on parse
bombs (``"not " * 4000``, ``"-" * 15000 + "1"``, thousands of chained ``+``) and
UnicodeEncodeError on a lone surrogate, which would end the whole run; here every such source
is one :class:`SourceParseError` with a reason, and the caller refuses that one feature.
"""

from __future__ import annotations

import ast
import warnings
from functools import lru_cache

from twolip.errors import SourceParseError

MAX_SOURCE_CHARS = 20_000
MAX_AST_NODES = 5_000
MAX_AST_DEPTH = 100
"""Nesting beyond this could overflow the C stack of the compiler; real features stay far below."""


def parse_source(
    source: object, max_chars: int = MAX_SOURCE_CHARS, filename: str = "<feature>"
) -> ast.Module:
    """The syntax tree of ``source``, within size, node and depth limits, never executed.

    Raises :class:`SourceParseError` for anything else: not a string, too long, a lone
    surrogate, a syntax error, a parse bomb, too many nodes or too deep a tree.
    """
    if not isinstance(source, str):
        raise SourceParseError(f"source must be a str, got {type(source).__name__}")
    if len(source) > max_chars:
        raise SourceParseError(f"too long: {len(source)} characters, the limit is {max_chars}")
    return _parse(source, filename)  # a fresh tree each time: callers may rewrite it


def source_node_count(source: object, max_chars: int = MAX_SOURCE_CHARS) -> int | None:
    """The number of syntax-tree nodes of ``source``, or None when it does not parse safely."""
    if not isinstance(source, str) or len(source) > max_chars:
        return None
    return _node_count_cached(source)


@lru_cache(maxsize=4096)
def _node_count_cached(source: str) -> int | None:
    try:
        tree = _parse(source, "<feature>")
    except SourceParseError:
        return None
    return sum(1 for _ in ast.walk(tree))


def _parse(source: str, filename: str) -> ast.Module:
    try:
        source.encode("utf-8")
    except UnicodeEncodeError as exc:
        bad = source[exc.start]
        raise SourceParseError(
            f"invalid text: a lone surrogate {bad!r} at character {exc.start}"
        ) from None
    try:
        with warnings.catch_warnings():  # e.g. SyntaxWarning for `x is 1`: not our business
            warnings.simplefilter("ignore")
            tree = ast.parse(source, filename, "exec")
    except SyntaxError as exc:
        raise SourceParseError(f"SyntaxError line {exc.lineno}: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise SourceParseError(
            f"too deeply nested to parse (the limit is {MAX_AST_DEPTH} levels)"
        ) from None
    except ValueError as exc:  # e.g. a null byte
        raise SourceParseError(f"SyntaxError: {exc}") from None
    problem = _shape_problem(tree)
    if problem is not None:
        raise SourceParseError(problem)
    return tree


def _shape_problem(tree: ast.AST) -> str | None:
    """Too many nodes or too deep a tree, found iteratively (no recursion of our own)."""
    count = 0
    stack: list[tuple[ast.AST, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_AST_NODES:
            return f"too large: more than {MAX_AST_NODES} syntax-tree nodes"
        if depth > MAX_AST_DEPTH:
            return f"too deeply nested: more than {MAX_AST_DEPTH} levels"
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return None
