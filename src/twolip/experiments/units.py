"""Deprecated: the old home of the sweep unit and its methods, kept so plug-ins written against
it still import. The unit record is now :mod:`twolip.experiments.unit` and the methods
:mod:`twolip.experiments.methods`; importing a name from here warns and hands back the same
object."""

from __future__ import annotations

import importlib
import warnings
from typing import Any

_MOVED = {
    **dict.fromkeys(("RUN_OPTIONS", "Unit", "settings_version"), "twolip.experiments.unit"),
    **dict.fromkeys(
        (
            "LLM_METHODS",
            "METHODS",
            "PLUGIN_GROUP",
            "Method",
            "MethodOutput",
            "Runner",
            "plugin_method",
            "plugin_names",
            "run_unit",
        ),
        "twolip.experiments.methods",
    ),
}


def __getattr__(name: str) -> Any:
    home = _MOVED.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"twolip.experiments.units.{name} moved to {home}.{name}; import it from there",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(importlib.import_module(home), name)
