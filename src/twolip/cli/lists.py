"""One list syntax for every list option of the command line: ``1,2,3``, ``1 2 3`` or both.

``add_list_option`` declares an option with ``nargs="+"`` whose words are split on commas and
flattened, so ``--demos 1,2 3`` is ``[1, 2, 3]``; choices are checked per item (argparse's own
check would see whole words such as ``"a,b"``). An empty item (``0,,1``, a trailing comma) is
refused rather than dropped, a number listed twice in an id list (``0,0``) too, and the option
given twice (``--tasks A --tasks B``): silently changing what was asked for hides a typo.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import Any


def split_words(words: str | Sequence[str]) -> list[str]:
    """Every comma- or space-separated item of ``words``; ValueError on an empty item."""
    if isinstance(words, str):
        words = [words]
    items = [part.strip() for word in words for part in word.split(",")]
    if "" in items:
        shown = " ".join(words)
        raise ValueError(
            f"expected comma- or space-separated items with no empty entries, got {shown!r}"
        )
    return items


def _int_item(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected whole numbers such as 0,1,2 or 0 1 2, got {text!r}") from None


class _ListAction(argparse.Action):
    """Flattens comma lists, converts each item and checks it against the choices."""

    def __init__(
        self,
        option_strings: Sequence[str],
        dest: str,
        item: Callable[[str], Any] = str,
        item_choices: Sequence[Any] | None = None,
        check: Callable[[list[Any]], Any] | None = None,
        **kwargs: Any,
    ) -> None:
        self.item = item
        self.item_choices = item_choices
        self.check = check
        super().__init__(option_strings, dest, nargs="+", **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        given = f"_{self.dest}_given"
        if getattr(namespace, given, False):  # --tasks A --tasks B: which one was meant?
            raise argparse.ArgumentError(
                self, "given twice; give one list (comma- or space-separated) instead"
            )
        setattr(namespace, given, True)
        try:
            items = split_words([] if values is None else values)
            if not items:
                raise ValueError("expected at least one value")
            converted = [self.item(text) for text in items]
        except ValueError as exc:
            raise argparse.ArgumentError(self, str(exc)) from None
        if self.item_choices is not None:
            bad = [v for v in converted if v not in self.item_choices]
            if bad:
                raise argparse.ArgumentError(
                    self,
                    f"invalid choice {bad[0]!r}: expected one of "
                    f"{', '.join(map(str, self.item_choices))} (comma- or space-separated)",
                )
        if self.check is not None:
            try:
                converted = self.check(converted)
            except ValueError as exc:
                raise argparse.ArgumentError(self, str(exc)) from None
        setattr(namespace, self.dest, converted)


def add_list_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    *flags: str,
    item: Callable[[str], Any] = str,
    choices: Sequence[Any] | None = None,
    check: Callable[[list[Any]], Any] | None = None,
    **kwargs: Any,
) -> argparse.Action:
    """A list option taking ``a,b,c`` or ``a b c``; ``item`` converts each item."""
    return parser.add_argument(
        *flags, action=_ListAction, item=item, item_choices=choices, check=check, **kwargs
    )


def _distinct(ids: list[int]) -> list[int]:
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise ValueError(
            f"{twice[0]} is listed twice in {','.join(map(str, ids))}; expected distinct numbers"
        )
    return ids


def add_ids_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, *flags: str, **kwargs: Any
) -> argparse.Action:
    """A list of distinct whole numbers (instance ids, demonstration counts)."""
    kwargs.setdefault("metavar", "N")
    return add_list_option(parser, *flags, item=_int_item, check=_distinct, **kwargs)
