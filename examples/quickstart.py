"""Learn CheckmateTactic from two demonstrations, read the rule, evaluate it, save it.

python examples/quickstart.py [OUT_DIR]
"""

import sys
from pathlib import Path

import twolip

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
policy = twolip.learn("CheckmateTactic", demos=[0, 1])
print(policy.rule)
test = policy.evaluate("test")
generated = policy.evaluate(20)
print(f"test: {test.success}/{test.total}, generated: {generated.success}/{generated.total}")
path = policy.save(out / "checkmate.json")
print(f"saved {path}; the same rule loads back:", twolip.Policy.load(path).rule == policy.rule)
