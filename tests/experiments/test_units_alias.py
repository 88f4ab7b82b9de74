"""The old module path of the sweep unit and its methods still imports, with a warning."""

from __future__ import annotations

import pytest

from twolip.experiments import methods, unit


def test_old_names_warn_and_are_the_same_objects() -> None:
    from twolip.experiments import units

    with pytest.warns(DeprecationWarning, match="moved to twolip.experiments.methods"):
        assert units.METHODS is methods.METHODS
    with pytest.warns(DeprecationWarning, match="moved to twolip.experiments.unit"):
        assert units.Unit is unit.Unit
    with pytest.warns(DeprecationWarning, match="MethodOutput moved"):
        from twolip.experiments.units import MethodOutput
    assert MethodOutput is methods.MethodOutput


def test_unknown_names_are_still_errors() -> None:
    from twolip.experiments import units

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = units.nope  # type: ignore[attr-defined]
