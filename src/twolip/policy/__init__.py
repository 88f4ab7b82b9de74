"""Level 2, "how to act": DNF rules over features, tree proposals, particle posterior, mixture.

:mod:`~twolip.policy.dnf` holds the rule type, :mod:`~twolip.policy.trees` proposes rules from
decision trees, :mod:`~twolip.policy.posterior` weighs them and :mod:`~twolip.policy.mixture`
acts with the weighted set.
"""
