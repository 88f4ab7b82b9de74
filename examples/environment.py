"""Play a learned policy in the game's gymnasium environment, step by step.

python examples/environment.py
"""

import twolip

policy = twolip.learn("CheckmateTactic", demos=[0, 1])
env = twolip.make_env("CheckmateTactic", instance=15)
obs, info = env.reset(seed=0)
for step in range(10):
    action = policy.act(obs)  # the environment's observation is the grid's token codes
    obs, reward, terminated, truncated, info = env.step(action)
    print(f"step {step}: click {tuple(int(x) for x in action)}, reward {reward}")
    if terminated or truncated:
        break
print("solved" if reward > 0 else "not solved")
env.close()
