"""DAgger: the learner drives, an expert labels every state it reaches (the heuristic driver, or a trained agent).

Behaviour cloning only sees the states a good driver visits; a clone that drifts off them has never been shown
how to recover, and its errors compound (Ross et al. 2011). DAgger fixes that with an expert that can be asked
at any state: here the heuristic drivers of :mod:`demo_rl.drivers`, which re-plan from wherever the vehicle is.
The expert reads the map and the vehicle's state (privileged information); the policy only sees its
observation, so the clone must learn to infer what the expert knows from the checkpoints and the lidar. The
expert can also be a trained agent (``DAggerConfig.expert``: a model, an ensemble or a run folder) that labels
from the learner's own observation: DAgger then distils it into one policy (e.g. an ensemble into one network).

imitation's ``SimpleDAggerTrainer`` asks its expert for actions through the observation alone, which our
expert cannot work from, so the loop is here. The BC steps minimise imitation's BC loss
(``BehaviorCloningLossCalculator``: negative log-likelihood, entropy bonus, L2) on minibatches drawn straight from
tensors (``bc.BC``'s data loader collates sample by sample, which dominated at DAgger's data sizes), and the β
schedule is imitation's ``LinearBetaSchedule``.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th

from demo_rl.agents.spec import EvaluationSpec
from demo_rl.envs.config import RANDOM_MAP_SEEDS, ObservationConfig
from demo_rl.policies.ppo import set_action_std
from demo_rl.pretrain.bc import evaluate_clone
from demo_rl.pretrain.config import BCConfig, DAggerConfig
from demo_rl.vehicles import vehicle_info


def beta(round_num: int, rampdown_rounds: int) -> float:
    """The share of expert actions in round ``round_num`` (imitation's ``LinearBetaSchedule``; round 0 is 1)."""
    if rampdown_rounds <= 0:
        return 1.0 if round_num == 0 else 0.0
    return min(1.0, max(0.0, (rampdown_rounds - round_num) / rampdown_rounds))


@dataclass
class RoundData:
    """What one round of collection gathered.

    Attributes:
        obs: ``(N, obs_dim)`` the visited observations.
        acts: ``(N, act_dim)`` the expert's action at each of them (clipped to [-1, 1]).
        episodes: episodes driven.
        successes: of which reached the goal.
        steps_by_learner: steps whose executed action was the learner's.
    """

    obs: np.ndarray
    acts: np.ndarray
    episodes: int
    successes: int
    steps_by_learner: int


def collect_round(
    policy: Any,
    env: Any,
    expert: Any,
    maps: list[tuple[int, float]],
    beta_r: float,
    rng: np.random.Generator,
    generator: Any = None,
) -> RoundData:
    """Drive one episode per ``(map seed, difficulty)`` in ``maps``; label every state with ``expert``'s action.

    Each step executes the expert's action with probability ``beta_r``, else the learner's deterministic one
    (:class:`~demo_rl.agents.ModelAgent`: an SB3 policy predicts like a model). The stored label is
    the expert's action, clipped to [-1, 1].
    ``env`` is a maze env of the expert's vehicle (its stall limit ends stuck episodes); the maps are
    ``generate_map(seed, difficulty, vehicle, generator)``.
    """
    from demo_rl.agents import ModelAgent
    from demo_rl.maps.generator import generate_map

    vehicle = env.unwrapped.vehicle
    learner = ModelAgent(policy)
    obs_rows: list[np.ndarray] = []
    act_rows: list[np.ndarray] = []
    successes = by_learner = 0
    for seed, difficulty in maps:
        m = generate_map(seed, difficulty, vehicle, generator)
        obs, _ = env.reset(seed=seed, options={"map": m})
        expert.reset(env)
        done = False
        info: dict[str, Any] = {}
        while not done:
            label = np.clip(np.asarray(expert.act(obs, env), dtype=np.float32).reshape(-1), -1.0, 1.0)
            obs_rows.append(np.asarray(obs, dtype=np.float32))
            act_rows.append(label)
            if beta_r >= 1.0 or rng.random() < beta_r:
                action = label
            else:
                action = learner.act(obs, env)
                by_learner += 1
            obs, _, terminated, truncated, info = env.step(action)
            done = bool(terminated or truncated)
        successes += bool(info.get("success", False))
    return RoundData(
        obs=np.stack(obs_rows),
        acts=np.stack(act_rows),
        episodes=len(maps),
        successes=successes,
        steps_by_learner=by_learner,
    )


def validation_spec(cfg: DAggerConfig) -> EvaluationSpec:
    """DAgger's validation maps: ``validation_maps`` maps at ``validation_difficulty`` generated from
    ``validation_seed + i`` (each reset with its map's seed), with the stall rule of ``validation_stall_s``."""
    return EvaluationSpec(
        random_maps=cfg.validation_maps,
        difficulty=cfg.validation_difficulty,
        seed=cfg.validation_seed,
        random_draw="map-seed",
        stall_s=cfg.validation_stall_s,
    )


def validation_success(
    policy: Any, vehicle: str, spec: EvaluationSpec | None, observation: ObservationConfig | None = None
) -> dict[str, float]:
    """Success rate and mean time (successes only) of the deterministic policy on ``spec``'s maps (None: no
    maps), in one batch."""
    from demo_rl.agents.batched import ModelBatch
    from demo_rl.agents.evaluator import run_spec

    wins: list[float] = []
    episodes = [] if spec is None else run_spec(spec, vehicle, ModelBatch(policy), observation=observation)
    for ep in episodes:
        if ep.rollout.info.get("success"):
            wins.append(float(ep.rollout.info["time_s"]))
        ep.close()
    return {
        "success_rate": len(wins) / len(episodes) if episodes else 0.0,
        "mean_time_s": float(np.mean(wins)) if wins else math.nan,
    }


def fit_epochs(
    policy: Any,
    optimiser: th.optim.Optimizer,
    loss_fn: Any,
    obs: np.ndarray,
    acts: np.ndarray,
    epochs: int,
    batch_size: int,
    rng: np.random.Generator,
) -> float:
    """``epochs`` shuffled passes of minibatch BC over (obs, acts); returns the last epoch's mean loss."""
    policy.set_training_mode(True)
    o, a = th.as_tensor(obs), th.as_tensor(acts)
    n = len(o)
    mean = math.nan
    for _ in range(epochs):
        order = th.as_tensor(rng.permutation(n))
        total = 0.0
        batches = 0
        for start in range(0, n - batch_size + 1 if n >= batch_size else 1, batch_size):
            idx = order[start : start + batch_size]
            metrics = loss_fn(policy, o[idx], a[idx])
            optimiser.zero_grad()
            metrics.loss.backward()
            optimiser.step()
            total += float(metrics.loss.detach())
            batches += 1
        mean = total / max(1, batches)
    policy.set_training_mode(False)
    return mean


def expert_config(vehicle: str, margin: float = 0.0) -> Any:
    """The heuristic driver's settings as DAgger's expert, keeping ``margin`` metres more from walls.

    Re-plans head back to the observed checkpoints, and the car leaves a manoeuvre the learner has strayed from
    instead of searching a new one towards the old goal (which labelled full-speed states with braking).
    """
    from dataclasses import replace

    from demo_rl.drivers import CarDriverConfig, DroneDriverConfig

    if vehicle_info(vehicle).steered:
        car = CarDriverConfig(rejoin_route=True, research_manoeuvres=False)
        return replace(car, clearance=car.clearance + margin, margin=car.margin + margin)
    drone = DroneDriverConfig(rejoin_route=True)
    return replace(drone, clearance=drone.clearance + margin, safety_distance=drone.safety_distance + margin)


def make_expert(cfg: DAggerConfig, vehicle: str, env: Any) -> Any:
    """DAgger's labelling expert on ``env``: the heuristic driver (:func:`expert_config`) or the trained agent
    in ``cfg.expert`` (:func:`~demo_rl.agents.load_agent`; a ModelError if it cannot be read or does not
    observe what ``env`` gives)."""
    if cfg.expert == "heuristic":
        from demo_rl.drivers import make_driver

        expert_cfg = expert_config(vehicle, cfg.expert_margin)
        return make_driver("heuristic", vehicle, env, config=expert_cfg)
    from demo_rl.agents import load_agent

    return load_agent(cfg.expert, vehicle, env)


def training_maps(cfg: DAggerConfig, n: int, rng: np.random.Generator) -> list[tuple[int, float]]:
    """``n`` (map seed, difficulty) pairs: seeds below :data:`RANDOM_MAP_SEEDS`, difficulties uniform."""
    seeds = rng.integers(0, RANDOM_MAP_SEEDS, size=n)
    levels = rng.uniform(cfg.difficulty_min, cfg.difficulty_max, size=n)
    return [(int(s), round(float(d), 3)) for s, d in zip(seeds, levels, strict=True)]


def _round_row(
    r: int,
    b: float,
    data: RoundData,
    aggregated: int,
    loss: float,
    val: dict[str, float],
    policy: Any,
    times: tuple[float, float, float],
) -> dict[str, Any]:
    """``metrics.json``'s row of round ``r`` (``times``: collection and training seconds, the round's start)."""
    collect_s, train_s, started = times
    fit = evaluate_clone(policy, th.as_tensor(data.obs), th.as_tensor(data.acts))
    return {
        "round": r,
        "beta": b,
        "episodes": data.episodes,
        "round_success_rate": data.successes / max(1, data.episodes),
        "round_steps": len(data.obs),
        "learner_steps": data.steps_by_learner,
        "aggregated_steps": aggregated,
        "bc_loss": loss,
        "round_action_mse": fit["action_mse"],
        "validation_success_rate": val["success_rate"],
        "validation_mean_time_s": None if math.isnan(val["mean_time_s"]) else val["mean_time_s"],
        "collect_s": round(collect_s, 2),
        "train_s": round(train_s, 2),
        "validate_s": round(time.perf_counter() - started - collect_s - train_s, 2),
    }


def _log_round(
    row: dict[str, Any], data: RoundData, val: dict[str, float], echo: Callable[[str], None], logger: Any
) -> None:
    """Say how round ``row`` went, and log its row to TensorBoard."""
    echo(
        f"DAgger round {row['round']}: β {row['beta']:.2f}, {data.episodes} episodes ({row['round_success_rate']:.0%} "
        f"reached the goal), {row['aggregated_steps']:,} labelled steps; validation success {val['success_rate']:.0%}"
        + (f", mean time {val['mean_time_s']:.1f} s" if not math.isnan(val["mean_time_s"]) else "")
    )
    if logger is not None:
        for k, v in row.items():
            if v is not None:
                logger.record(f"dagger/{k}", v)
        logger.dump(row["round"])


def _finish(
    policy: Any,
    cfg: DAggerConfig,
    bc_cfg: BCConfig,
    history: list[dict[str, Any]],
    best: tuple[int, float],
    aggregated: int,
    echo: Callable[[str], None],
) -> dict[str, Any]:
    """Set the kept round's std to ``bc_cfg.post_bc_std``, say so; returns DAgger's metrics."""
    best_round, best_success = best
    learned_std = th.exp(policy.log_std.detach()).flatten().tolist()
    set_action_std(policy, bc_cfg.post_bc_std)
    echo(
        f"DAgger: kept round {best_round} (validation success {best_success:.0%}); the learned std "
        f"{', '.join(f'{x:.2f}' for x in learned_std)} is then set to {bc_cfg.post_bc_std}"
    )
    return {
        "history": history,
        "best_round": best_round,
        "best_validation_success_rate": best_success,
        "validation_maps": {
            "count": cfg.validation_maps,
            "difficulty": cfg.validation_difficulty,
            "first_seed": cfg.validation_seed,
            "stall_s": cfg.validation_stall_s,
        },
        "aggregated_steps": aggregated,
        "learned_std": learned_std,
        "post_bc_std": bc_cfg.post_bc_std,
    }


def train_dagger(
    policy: Any,
    vehicle: str,
    cfg: DAggerConfig,
    bc_cfg: BCConfig,
    rng: np.random.Generator,
    *,
    observation: ObservationConfig | None = None,
    seed_data: tuple[np.ndarray, np.ndarray] | None = None,
    logger: Any = None,
    echo: Callable[[str], None] = print,
    progress_bar: bool = True,
    on_round: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    expert: Any = None,
) -> dict[str, Any]:
    """Run DAgger on ``policy`` (in place; the best round's weights are kept); returns the metrics.

    ``observation`` is what the learner observes (:class:`~demo_rl.envs.config.ObservationConfig`).
    ``seed_data`` (observations, actions), e.g. from demo files, joins the aggregated data from the start.
    ``on_round(r, obs, acts)`` is called after every round with the aggregated data (the policy then holds the
    round's weights), so a long run can keep its data and policies as it goes. ``expert`` is a model expert
    already loaded (pretraining checks it before writing any file); by default :func:`make_expert` builds it.
    """
    from imitation.algorithms.bc import BehaviorCloningLossCalculator

    from demo_rl.envs.registration import env_class
    from demo_rl.maps.generator import GeneratorConfig

    cls = env_class(vehicle)
    obs = observation or ObservationConfig()
    env = cls(map=None, stall_timeout_s=cfg.stall_timeout_s, observation=obs)
    if expert is None:
        expert = make_expert(cfg, vehicle, env)
    generator = GeneratorConfig(serpentine_fraction=cfg.serpentine_fraction)
    val_spec = validation_spec(cfg) if cfg.validation_maps else None
    loss_fn = BehaviorCloningLossCalculator(ent_weight=bc_cfg.ent_weight, l2_weight=bc_cfg.l2_weight)
    optimiser = th.optim.Adam(policy.parameters(), lr=bc_cfg.learning_rate)
    obs_parts: list[np.ndarray] = []
    act_parts: list[np.ndarray] = []
    if seed_data is not None:
        obs_parts.append(np.asarray(seed_data[0], dtype=np.float32))
        act_parts.append(np.asarray(seed_data[1], dtype=np.float32))
    history: list[dict[str, Any]] = []
    best: tuple[float, float] = (-1.0, -math.inf)
    best_state = copy.deepcopy(policy.state_dict())
    best_round = -1
    bar: Any = None
    if progress_bar:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.rounds + 1, desc="DAgger rounds", unit="round", dynamic_ncols=True)
    try:
        for r in range(cfg.rounds + 1):
            started = time.perf_counter()
            b = beta(r, cfg.beta_rampdown_rounds)
            n = cfg.expert_episodes if r == 0 else cfg.episodes_per_round
            data = collect_round(policy, env, expert, training_maps(cfg, n, rng), b, rng, generator)
            collect_s = time.perf_counter() - started
            obs_parts.append(data.obs)
            act_parts.append(data.acts)
            all_obs, all_acts = np.concatenate(obs_parts), np.concatenate(act_parts)
            loss = fit_epochs(
                policy, optimiser, loss_fn, all_obs, all_acts, cfg.epochs_per_round, bc_cfg.batch_size, rng
            )
            train_s = time.perf_counter() - started - collect_s
            val = validation_success(policy, vehicle, val_spec, obs)
            row = _round_row(r, b, data, len(all_obs), loss, val, policy, (collect_s, train_s, started))
            history.append(row)
            _log_round(row, data, val, echo, logger)
            score = (val["success_rate"], -val["mean_time_s"] if not math.isnan(val["mean_time_s"]) else -math.inf)
            if on_round is not None:
                on_round(r, all_obs, all_acts)
            if score >= best:
                best, best_round = score, r
                best_state = copy.deepcopy(policy.state_dict())
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"val {val['success_rate']:.0%}")
    finally:
        if bar is not None:
            bar.close()
        env.close()
    policy.load_state_dict(best_state)
    aggregated = int(sum(len(o) for o in obs_parts))
    return _finish(policy, cfg, bc_cfg, history, (best_round, best[0]), aggregated, echo)
