"""The development suite: grid tasks written outside twolip, on its public game API, to choose
the learner's defaults across tasks (``studies/``). Importing the package registers every task
(the package's entry points do the same for an installed copy)."""

from __future__ import annotations

from twolip.games import register

TASKS: dict[str, str] = {
    "KnightHop": "twolip_suite.knighthop:KnightHop",
    "BishopSight": "twolip_suite.bishopsight:BishopSight",
    "NearestApple": "twolip_suite.nearestapple:NearestApple",
    "SproutThree": "twolip_suite.sproutthree:SproutThree",
    "LampParity": "twolip_suite.lampparity:LampParity",
    "SquareCompletion": "twolip_suite.squarecompletion:SquareCompletion",
    "ArrowTargets": "twolip_suite.arrowtargets:ArrowTargets",
    "LowestTower": "twolip_suite.lowesttower:LowestTower",
    "CleanPath": "twolip_suite.cleanpath:CleanPath",
    "RowParity": "twolip_suite.rowparity:RowParity",
    "StackOfThree": "twolip_suite.stackofthree:StackOfThree",
}
"""Task name -> ``"module:Class"``; the package's entry points list the same."""

for _name, _target in TASKS.items():
    register(_name, _target)
