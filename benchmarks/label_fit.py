"""How well can an MLP fit a DAgger run's labels? Held-out action MSE by network (a capacity diagnostic).

Usage: ``python benchmarks/label_fit.py RUN/dagger_data.npz EPOCHS``. A random 10 % of the labelled states is held
out; each network (SB3's default 256 × 256 tanh, and 512 × 512 × 512 ReLU) is trained with Adam (lr 1e-3,
minibatch 512) on the mean squared error to the expert's actions, one torch thread, printing train and held-out
MSE every 5 epochs. Plain MSE, not the BC loss of pretraining: it measures whether the labels can be fitted.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import torch as th

th.set_num_threads(1)
data = np.load(sys.argv[1])
obs, acts = th.tensor(data["obs"]), th.tensor(data["acts"])
epochs = int(sys.argv[2])
rng = np.random.default_rng(0)
idx = rng.permutation(len(obs))
k = len(obs) // 10
test, train = idx[:k], idx[k:]
for arch, act in [((256, 256), th.nn.Tanh), ((512, 512, 512), th.nn.ReLU)]:
    th.manual_seed(0)
    layers: list[th.nn.Module] = []
    n = obs.shape[1]
    for h in arch:
        layers += [th.nn.Linear(n, h), act()]
        n = h
    net = th.nn.Sequential(*layers, th.nn.Linear(n, acts.shape[1]))
    opt = th.optim.Adam(net.parameters(), 1e-3)
    t0 = time.time()
    for ep in range(epochs):
        order = rng.permutation(train)
        for i in range(0, len(order), 512):
            b = order[i : i + 512]
            loss = ((net(obs[b]) - acts[b]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        if ep % 5 == 4 or ep == epochs - 1:
            with th.no_grad():
                fit = ((net(obs[train[:20000]]) - acts[train[:20000]]) ** 2).mean().item()
                held = ((net(obs[test]) - acts[test]) ** 2).mean().item()
            wall = f"{time.time() - t0:.0f}s"
            print(arch, ep + 1, "train", round(fit, 4), "held-out", round(held, 4), wall, flush=True)
