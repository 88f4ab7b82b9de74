"""The learner as a scikit-learn estimator: clone it, set a parameter, fit, score.

python examples/estimator.py
"""

from sklearn.base import clone

import twolip

base = twolip.TwoLIPImitator(task="TwoPileNim")
for particles in (5, 25):
    model = clone(base).set_params(num_particles=particles)
    model.fit([0, 1])
    print(f"num_particles={particles}: test success {model.score():.2f}")
    print(model)
