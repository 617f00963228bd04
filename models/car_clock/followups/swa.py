"""A one-off test: average the weights of several DAgger rounds of one run (SWA over constant-learning-rate BC).

    python swa.py OUT.zip ROUND.zip [ROUND.zip ...]

The rounds' policies are averaged parameter by parameter and the std is then set to 0.15, as DAgger does for
the round it keeps. With a mixture head the components of different rounds need not line up, so their average
can be a worse policy than any of them (``swa_val50.txt``).
"""

import math
import sys

import torch as th
from stable_baselines3 import PPO


def main(out: str, paths: list[str]) -> None:
    models = [PPO.load(p, device="cpu") for p in paths]
    states = [m.policy.state_dict() for m in models]
    average = {k: sum(s[k].float() for s in states) / len(states) for k in states[0]}
    model = models[-1]
    model.policy.load_state_dict(average)
    with th.no_grad():
        model.policy.log_std.fill_(math.log(0.15))
    model.save(out)
    print("averaged", len(paths), "->", out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
