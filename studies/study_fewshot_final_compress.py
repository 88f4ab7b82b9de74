"""``studies/study_fewshot.py`` with clause re-induction only in the final fit.

The guided proposer's screening and validation posteriors come from
``PolicyLearner.single_seed()``; here that copy has ``compress=0``, so the libraries are the
ones learnt without re-induction and only the returned policy is re-induced. It measures
whether re-induction should also shape which features the guided proposer keeps
(``studies/results/fewshot/compress_ten3.csv``, ``compress_ten4.csv``).

Run:  python studies/study_fewshot_final_compress.py [study_fewshot.py arguments]
"""

from __future__ import annotations

import runpy
import sys
from dataclasses import replace
from pathlib import Path

from twolip.learner import PolicyLearner


def _single_seed_without_compress(self: PolicyLearner) -> PolicyLearner:
    return replace(self, tree_seeds=self.tree_seeds[:1], compress=0)


if __name__ == "__main__":
    PolicyLearner.single_seed = _single_seed_without_compress  # type: ignore[method-assign]
    study = Path(__file__).with_name("study_fewshot.py")
    sys.argv = [str(study), *sys.argv[1:]]
    runpy.run_path(str(study), run_name="__main__")
