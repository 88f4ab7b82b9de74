"""Attributes of a package imported on first use (PEP 562), so that importing the package, and
with it every ``twolip`` command, ``--help`` included, pays only for what it uses."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def lazy_attributes(
    package: str, modules: Mapping[str, str], namespace: dict[str, Any]
) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package`` that imports ``modules[name]`` (a module path)
    on the first use of ``name``, and keeps the value in ``namespace`` (the package's globals)
    so the next use is a plain lookup."""

    def attribute(name: str) -> Any:
        module = modules.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(module), name)
        namespace[name] = value
        return value

    return attribute
