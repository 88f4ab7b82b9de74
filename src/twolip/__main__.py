"""``python -m twolip``: the same command line as ``twolip``."""

from twolip.cli import run

run()
