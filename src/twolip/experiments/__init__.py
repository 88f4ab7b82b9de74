"""Running and reporting experiments: the HTML run report written by ``twolip run``."""
