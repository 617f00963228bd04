"""How the shipped car clone acts on the standstill states DAgger labelled: does it pick a side or average?"""
import sys
import numpy as np
from stable_baselines3 import PPO
d = np.load(sys.argv[2]); o, a = d["obs"], d["acts"]
model = PPO.load(sys.argv[1])
still = np.abs(o[:, 8]) < 0.05
pred, _ = model.predict(o[still], deterministic=True)
lab = a[still]
decided = np.abs(lab[:, 0]) >= 0.5
print(f"standstill states: {still.sum()} of {len(o)}; labels with |throttle| >= 0.5: {decided.sum()}")
p = pred[decided, 0]; l = lab[decided, 0]
print(f"clone |throttle| < 0.2 on those: {np.mean(np.abs(p) < 0.2):.1%}; same sign as the label: {np.mean(np.sign(p) == np.sign(l)):.1%}; opposite sign with |throttle| >= 0.2: {np.mean((np.sign(p) != np.sign(l)) & (np.abs(p) >= 0.2)):.1%}")
moving = np.abs(o[:, 8]) >= 0.05
pm, _ = model.predict(o[moving][:50000], deterministic=True); lm = a[moving][:50000]
dm = np.abs(lm[:, 0]) >= 0.5
print(f"moving states (first 50,000): clone |throttle| < 0.2 where the label is decided: {np.mean(np.abs(pm[dm,0]) < 0.2):.1%}; same sign: {np.mean(np.sign(pm[dm,0]) == np.sign(lm[dm,0])):.1%}")
