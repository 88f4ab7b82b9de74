"""LPP (Silver et al. 2020) as a baseline: its learning and acting choices on the oracle DSL.

``dsl`` runs twolip's own learner on the LPP grammar's programs; this runs the same
programs through the choices of the original LPP code instead, so that the LPP anchor
(``../shared/anchors/lpp_fewshot.md``) can be checked seed by seed and LPP's algorithm measured
on boards whose figures were never published (``studies/study_larger_boards.py --methods
lpp``). What each setting stands for:

- every non-expert cell of a state is a negative, clicks equivalent to the expert's and ties it
  took later included (``DatasetSettings(equivalent="negative", reordered="negative")``);
- trees on plain weights fit on every 10th prefix of the programs in prior order, five tree
  seeds, whole trees only, no clause re-induction, no per-token rule, no backup posterior;
- a rule's log likelihood is, per state, ``-log`` of the number of cells it allows when it
  allows the expert's click, and practically ``-inf`` otherwise (``eps`` 1e-300: LPP discards
  inconsistent rules; ``require_consistent`` keeps only the consistent ones to act);
- its prior is the sum of its literals' grammar log-probabilities, with no structural term;
- the 25 best rules act by summed weight over the cells each allows, and the first best cell
  in row-major order is clicked (``np.argmax``): cell (0, 0) where no rule allows anything;
- where no candidate allows every expert click LPP has no policy: this one then allows no cell
  (``require_consistent``), and so clicks (0, 0) in every state.

Known differences left: the every-10th prefixes run over the programs that survive filtering
(constant and duplicate columns dropped) and also offer the whole library, where LPP never
offers its last up to 9 programs; the trees are scikit-learn's (``tree_learner="sklearn"``), so
ties between equally good tree splits follow its seeds as in LPP, but on merged rows. :func:`lpp_settings` puts these together for
:func:`~twolip.pipeline.learn_policy`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twolip.errors import TwolipError
from twolip.progress import log

if TYPE_CHECKING:
    from twolip.pipeline import LearnSettings

LPP_LEARNER: dict[str, Any] = {
    "num_particles": 25,
    "likelihood": "state",
    "eps_fn": 1e-300,
    "beta": 1.0,
    "alpha": 0.0,
    "feature_prior_weight": 1.0,
    "act": "admissibility",
    "ties": "first",
    "require_consistent": True,
    "tree_seeds": (0, 1, 2, 3, 4),
    "prefix_step": 10,
    "cut_depth": 0,
    "balance": "plain",
    "tree_learner": "sklearn",
    "compress": 0,
    "token_trees": False,
    "backoff": 0.0,
}
""":class:`~twolip.learner.PolicyLearner` fields for the LPP baseline (see the module)."""

LPP_PROGRAMS: dict[str, int] = {"TwoPileNim": 31, "Chase": 1000}
"""The LPP anchor's program budgets where they are not 2000."""
LPP_DEFAULT_PROGRAMS = 2000
"""The budget of every other task: the anchor's for the rest of the paper's tasks, and the
oracle DSL's default for a task the anchor never ran."""


def lpp_programs(task: str) -> int:
    """The number of grammar programs the LPP anchor used for ``task``; a task outside the
    paper's has no anchor budget, which is said (once per task) before the default is used."""
    from twolip.games import PAPER_TASKS

    if task not in PAPER_TASKS:
        _say_no_anchor(task)
    return LPP_PROGRAMS.get(task, LPP_DEFAULT_PROGRAMS)


@cache
def _say_no_anchor(task: str) -> None:
    log.info(
        "%s: the LPP anchor has no program budget for this task (it ran the paper's five); "
        "using %d programs (set one with lpp:N or --programs N)",
        task,
        LPP_DEFAULT_PROGRAMS,
    )


LPP_DATASET: dict[str, Any] = {
    "negatives": "all",
    "equivalent": "negative",
    "reordered": "negative",
}
""":class:`~twolip.data.DatasetSettings` fields: every non-expert cell a negative, clicks
equivalent to the expert's and ties it took later included."""


@dataclass(frozen=True)
class AnchorDraw:
    """One row of the LPP anchor: the original LPP code on one demonstration draw."""

    task: str
    num_demos: int
    seed: int
    demonstrations: tuple[int, ...]
    programs: int
    successes: int
    """Held-out successes of 10 (canonical instances 10-19, horizon 200)."""
    learn_seconds: float
    """LPP's own learning time, as reported (noisy: other work ran alongside)."""


_ROW = re.compile(
    r"^\| (\w+) \| (\d+) \| (\d+) \| \[([\d, ]+)\] \| (\d+) \| (\d+) \| (\d+(?:\.\d+)?) \|$"
)


def read_anchor(path: Path) -> list[AnchorDraw]:
    """The draws of an anchor table like ``../shared/anchors/lpp_fewshot.md`` (rows ``| task |
    n | seed | [demos] | programs | successes | learn s |``); :class:`TwolipError` when the file
    is missing or holds no such row."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:  # e.g. a binary file given by mistake
        raise TwolipError(
            f"cannot read the LPP anchor {path}: {exc}; expected a UTF-8 Markdown table"
        ) from exc
    out = []
    for line in text.splitlines():
        m = _ROW.match(line.strip())
        if m:
            demos = tuple(int(x) for x in m[4].split(","))
            out.append(
                AnchorDraw(m[1], int(m[2]), int(m[3]), demos, int(m[5]), int(m[6]), float(m[7]))
            )
    if not out:
        raise TwolipError(
            f"{path}: expected rows '| task | n | seed | [demos] | programs | successes | "
            "learn s |', found none"
        )
    return out


def lpp_settings(seed: int, programs: int, **changes: Any) -> LearnSettings:
    """Settings that run the LPP baseline: the oracle DSL's first ``programs`` programs through
    :data:`LPP_LEARNER` at every number of demonstrations, with :data:`LPP_DATASET`, and no pair
    refit (the LPP code's rules as it learns them); ``changes`` are other
    :class:`~twolip.pipeline.LearnSettings` fields (e.g. ``workers``)."""
    from twolip.data import DatasetSettings
    from twolip.learner import PolicyLearner
    from twolip.pipeline import LearnSettings

    return LearnSettings(
        proposer="dsl",
        programs=programs,
        few_shot_max_demos=0,
        oracle_compress=None,
        pair_features_above=None,
        dataset=DatasetSettings(**LPP_DATASET),
        learner=PolicyLearner(seed=seed, **LPP_LEARNER),
        **changes,
    )
