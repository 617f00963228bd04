"""How a car clone acts on the standstill states DAgger labelled: does it pick a side or average the two?

    python standstill_fit.py POLICY.zip DAGGER_DATA.npz

A standstill is |forward speed| < 0.05 of its scale (the first ``velocity`` slot of the car's observation
layout); a decided label has
|throttle| >= 0.5. Moving states are the first 50,000 others.
"""

import sys

import numpy as np
from stable_baselines3 import PPO

from demo_rl.finetune.vec import env_class


def forward_speed_slot() -> int:
    """The observation index of the car's forward speed, from the env's observation layout."""
    env = env_class("car")(map="C")
    slot = next(f.start for f in env.observation_layout if f.name == "velocity")
    env.close()
    return slot


def main(policy: str, data: str) -> None:
    arrays = np.load(data)
    obs, acts = arrays["obs"], arrays["acts"]
    model = PPO.load(policy)
    vf = forward_speed_slot()
    still = np.abs(obs[:, vf]) < 0.05
    pred, _ = model.predict(obs[still], deterministic=True)
    label = acts[still]
    decided = np.abs(label[:, 0]) >= 0.5
    print(f"standstill states: {still.sum()} of {len(obs)}; labels with |throttle| >= 0.5: {decided.sum()}")
    p, lab = pred[decided, 0], label[decided, 0]
    undecided = np.mean(np.abs(p) < 0.2)
    same = np.mean(np.sign(p) == np.sign(lab))
    opposite = np.mean((np.sign(p) != np.sign(lab)) & (np.abs(p) >= 0.2))
    print(
        f"clone |throttle| < 0.2 on those: {undecided:.1%}; same sign as the label: {same:.1%}; "
        f"opposite sign with |throttle| >= 0.2: {opposite:.1%}"
    )
    moving = ~still
    pm, _ = model.predict(obs[moving][:50000], deterministic=True)
    lm = acts[moving][:50000]
    dm = np.abs(lm[:, 0]) >= 0.5
    print(
        f"moving states (first 50,000): clone |throttle| < 0.2 where the label is decided: "
        f"{np.mean(np.abs(pm[dm, 0]) < 0.2):.1%}; same sign: {np.mean(np.sign(pm[dm, 0]) == np.sign(lm[dm, 0])):.1%}"
    )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
