"""``python -m twolip``: the same command line as ``twolip``."""

import sys

from twolip.cli import main

sys.exit(main())
