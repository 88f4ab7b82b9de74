"""``python -m twolip.cli``."""

import sys

from twolip.cli import main

sys.exit(main())
