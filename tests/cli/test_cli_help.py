"""Every command's help: each option explained, its default shown, one vocabulary throughout."""

from __future__ import annotations

import argparse

import pytest

from twolip.cli import build_parser, leaf_parsers

QUIET = {"-h", "--help", "--version", "-q", "--quiet", "-v", "--verbose"}


def commands() -> list[tuple[str, argparse.ArgumentParser]]:
    """(name, parser) of every subcommand that runs something."""
    return [(parser.prog, parser) for parser in leaf_parsers(build_parser())]


COMMANDS = commands()


def test_every_command_is_walked() -> None:
    names = {name.removeprefix("twolip ") for name, _ in COMMANDS}
    for expected in ("learn", "run", "curves", "ablate", "records import", "features export"):
        assert expected in names


@pytest.mark.parametrize(("name", "parser"), COMMANDS, ids=[n for n, _ in COMMANDS])
def test_every_option_is_explained_with_its_default(
    name: str, parser: argparse.ArgumentParser
) -> None:
    formatter = parser._get_formatter()
    for action in parser._actions:
        if not action.option_strings or action.help == argparse.SUPPRESS:
            continue
        if set(action.option_strings) & QUIET:
            continue
        assert action.help, f"{name} {action.option_strings[0]} has no help"
        shown = formatter._expand_help(action)
        if action.default not in (None, False, argparse.SUPPRESS):
            assert "default" in shown.lower(), f"{name} {action.option_strings[0]}: {shown}"


@pytest.mark.parametrize(("name", "parser"), COMMANDS, ids=[n for n, _ in COMMANDS])
def test_one_vocabulary(name: str, parser: argparse.ArgumentParser) -> None:
    flags = {f for a in parser._actions for f in a.option_strings}
    assert "--output" not in flags, f"{name}: outputs are --out"
    for action in parser._actions:
        if "-o" in action.option_strings:
            assert "--out" in action.option_strings, f"{name}: -o is short for --out"
        if "--demos" in action.option_strings and action.help != argparse.SUPPRESS:
            assert "instances" in action.help, f"{name}: --demos names instances"
        if "--num-demos" in action.option_strings:
            assert "instances" not in (action.help or "") or "draw" in (action.help or "")
