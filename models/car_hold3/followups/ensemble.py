"""Evaluate an ensemble of DAgger clones that vote by likelihood (an experiment; see `ensemble_rule.md`).

At every step each member proposes its deterministic action (the mean of its most probable mixture component),
and the ensemble takes the proposal with the largest summed log-likelihood under all members. Averaging the
proposals instead could land between two manoeuvres (left and right of an obstacle); the vote always picks one
that some member would take and that the others find likely. ``--rule mean`` averages them, for comparison.

Usage: python models/car_hold3/followups/ensemble.py --rule vote|mean MEMBER.zip ... -- EVALUATE_ARGS
(EVALUATE_ARGS as for `demo-rl evaluate`: --maps, --random, --difficulty, --seed, --json). The members must share
one observation layout and clock (one recipe). Prints the evaluation table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch as th


class EnsembleModel:
    """Duck-types the part of an SB3 model that :class:`demo_rl.envs.rollout.ModelAgent` uses."""

    def __init__(self, members: list[Any], rule: str) -> None:
        self.members, self.rule = members, rule
        self.observation_space = members[0].observation_space
        self.action_space = members[0].action_space
        self.observation_options = getattr(members[0], "observation_options", None)

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        with th.no_grad():
            x = th.as_tensor(np.asarray(obs, dtype=np.float32)[None])
            dists = [m.policy.get_distribution(x) for m in self.members]
            proposals = th.cat([d.mode() for d in dists])  # (M, action_dim)
            if self.rule == "mean":
                action = proposals.mean(0)
            else:
                score = sum(d.log_prob(proposals) for d in dists)  # each d broadcasts over the M proposals
                action = proposals[int(th.argmax(score))]
        low, high = self.action_space.low, self.action_space.high
        return np.clip(action.numpy(), low, high), None


def main() -> None:
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    parser = argparse.ArgumentParser()
    parser.add_argument("--rule", choices=("vote", "mean"), default="vote")
    parser.add_argument("members", nargs="+")
    args = parser.parse_args(argv[:split])
    eval_args = argv[split + 1 :]

    import demo_rl.evaluate.evaluation as evaluation
    from demo_rl.cli.app import app
    from demo_rl.evaluate.agents import _load_model, load_agent

    models = [_load_model(Path(p)) for p in args.members]
    options = {str(getattr(m, "observation_options", None)) for m in models}
    if len(options) != 1:
        raise SystemExit(f"the members' observation options differ: {sorted(options)}")
    ensemble = EnsembleModel(models, args.rule)

    def load(spec: str, vehicle: str, env: Any) -> Any:
        agent = load_agent(args.members[0] if spec == "ensemble" else spec, vehicle, env)
        if spec == "ensemble":
            agent.model = ensemble
        return agent

    evaluation.load_agent = load  # type: ignore[assignment]
    sys.argv = ["demo-rl", "evaluate", "--agent", "ensemble", "--vehicle", "car", *eval_args]
    app()


if __name__ == "__main__":
    main()
