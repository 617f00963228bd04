import itertools
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import demo_rl  # noqa: F401  (registers the envs)
from demo_rl.envs.car import CarMazeEnv
from demo_rl.envs.drone import DroneMazeEnv
from demo_rl.errors import ConfigError, InvalidAction, MapError
from demo_rl.geometry import points_in_polygon
from demo_rl.maps.model import MazeMap, Pose

ENV_IDS = ["demo_rl/CarMaze-v0", "demo_rl/DroneMaze-v0"]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("map_spec", [None, "C"])
def test_gymnasium_check_env(env_id: str, map_spec: str | None) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, map=map_spec, difficulty=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_without_warnings(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id).unwrapped, warn=True)


def _rollout(env: gym.Env, seed: int, steps: int) -> list:
    out = []
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out.append(obs.copy())
    for _ in range(steps):
        obs, r, te, tr, info = env.step(env.action_space.sample())
        out.append((obs.copy(), r, te, tr, info["collisions"]))
        if te or tr:
            obs, _ = env.reset()
            out.append(obs.copy())
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_trajectory(env_id: str) -> None:
    a = _rollout(gym.make(env_id, difficulty=0.9), 3, 400)
    b = _rollout(gym.make(env_id, difficulty=0.9), 3, 400)
    c = _rollout(gym.make(env_id, difficulty=0.9), 4, 400)

    def flat(tr: list) -> np.ndarray:
        return np.concatenate([np.ravel(x[0] if isinstance(x, tuple) else x) for x in tr])

    assert np.array_equal(flat(a), flat(b)) and [x[1:] for x in a if isinstance(x, tuple)] == [
        x[1:] for x in b if isinstance(x, tuple)
    ]
    assert not np.array_equal(flat(a)[:22], flat(c)[:22])


def test_spaces_and_layout() -> None:
    car, drone = CarMazeEnv(map="A"), DroneMazeEnv(map="A")
    assert car.observation_space.shape == (22,) and drone.observation_space.shape == (35,)
    assert car.action_space.shape == (2,) == drone.action_space.shape
    assert [f.name for f in car.observation_layout] == ["checkpoints", "velocity", "lidar"]
    assert [f.name for f in drone.observation_layout][-1] == "max_accel"
    assert car.observation_layout[-1].stop == 22 and drone.observation_layout[-1].stop == 35
    assert len(car.ray_angles) == 12 and np.sum(np.abs(car.ray_angles) <= math.pi / 2) == 9
    assert len(drone.ray_angles) == 24


def test_driving_straight_passes_checkpoints_and_reaches_the_goal(open_map: MazeMap) -> None:
    env = CarMazeEnv(map=open_map)
    obs, info = env.reset(seed=0)
    k = info["checkpoints_total"]
    assert k == math.ceil(50 / 6)
    # The first checkpoint lies straight ahead in the car frame: x > 0, y = 0.
    assert obs[0] > 0 and obs[1] == pytest.approx(0.0, abs=1e-6)
    total, rewards = 0.0, []
    for _ in range(400):
        obs, r, te, tr, info = env.step(np.array([1.0, 0.0]))
        total += r
        rewards.append(r)
        if te or tr:
            break
    assert te and not tr and info["success"] and info["is_success"]
    assert info["checkpoints_passed"] == k and info["collisions"] == 0
    assert total == pytest.approx(k - 0.1 * info["time_s"], abs=1e-6)
    assert max(rewards) == pytest.approx(1.0 - 0.005)
    assert 40 < info["path_length_m"] < 52
    assert 3.0 < info["time_s"] < 6.0


def test_driving_into_a_wall_is_one_crash_with_penalty() -> None:
    m = MazeMap("wall", (30.0, 20.0), Pose(5.0, 10.0, math.pi), (25.0, 10.0), ())
    env = CarMazeEnv(map=m)
    env.reset(seed=0)
    rewards, infos = [], []
    for _ in range(60):  # reverse-facing start: full throttle drives into the left wall
        _, r, _, _, info = env.step(np.array([1.0, 0.0]))
        rewards.append(r)
        infos.append(info)
    assert infos[-1]["collisions"] == 1
    crash_step = next(i for i, inf in enumerate(infos) if inf["collisions"] == 1)
    assert rewards[crash_step] == pytest.approx(-3.0 - 0.005)
    assert env.vehicle_state()["x"] > 1.8  # the wall stopped it: centre ~half a car length from x = 0


def test_drone_acceleration_halves_on_each_crash() -> None:
    m = MazeMap("wall", (30.0, 20.0), Pose(5.0, 10.0, 0.0), (25.0, 10.0), ())
    env = DroneMazeEnv(map=m)
    obs, info = env.reset(seed=0)
    assert obs[-1] == pytest.approx(1.0) and info["max_accel"] == pytest.approx(9.0)
    r_crash = None
    for _ in range(40):
        obs, r, _, _, info = env.step(np.array([-1.0, 0.0]))
        if info["collisions"] == 1 and r_crash is None:
            r_crash = r
    assert info["collisions"] == 1
    assert r_crash == pytest.approx(-0.1 - 0.005)
    assert info["max_accel"] == pytest.approx(4.5) and obs[-1] == pytest.approx(0.5)


def test_truncation_at_the_time_limit() -> None:
    env = CarMazeEnv(map="A")
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, te, tr, info = env.step(np.zeros(2))
        steps += 1
        if te or tr:
            break
    assert tr and not te and steps == 3000 and info["time_s"] == pytest.approx(150.0)
    assert not info["success"]


def test_skipping_checkpoints_pays_the_skipped_ones() -> None:
    env = CarMazeEnv(map=MazeMap("open", (60.0, 20.0), Pose(5.0, 10.0, 0.0), (55.0, 10.0), ()))
    env.reset(seed=0)
    gained = env._advance_checkpoints((5.0, 10.0), (5.0 + 3 * 5.6, 10.0))  # jump to the 3rd checkpoint
    assert gained == 3 and env._next_cp == 3


def test_concave_obstacle_collides_in_its_pocket() -> None:
    # A U opening to +x; the drone starts inside the pocket and flies into its back wall.
    u = [[20, 10], [40, 10], [40, 14], [26, 14], [26, 26], [40, 26], [40, 30], [20, 30]]
    m = MazeMap("u", (60.0, 40.0), Pose(32.0, 20.0, 0.0), (55.0, 20.0), (np.array(u, float),))
    env = DroneMazeEnv(map=m)
    env.reset(seed=0)
    lidar = env.lidar_distances()
    assert lidar[12] == pytest.approx(32.0 - 26.0)  # the ray pointing -x hits the pocket's back wall
    assert lidar[6] == pytest.approx(26.0 - 20.0)  # +y hits the upper arm
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([-1.0, 0.0]))
    assert info["collisions"] == 1
    assert 26.3 < env.vehicle_state()["x"] < 27.0  # radius 0.5 beyond the wall, minus contact slop


def test_lidar_matches_pymunk_ray_queries(rng: np.random.Generator) -> None:
    from demo_rl.bench.reference_env import ReferenceCarEnv

    fast, ref = CarMazeEnv(difficulty=1.0), ReferenceCarEnv(difficulty=1.0)
    for seed in range(3):
        fast.reset(seed=seed)
        ref.reset(seed=seed)
        for _ in range(20):
            x, y = rng.uniform(2, 78, size=2)
            if any(points_in_polygon(np.array([[x, y]]), p)[0] for p in fast.maze_map.obstacles):
                continue  # pymunk reports 0 from inside a shape; the lidar never starts inside
            a = rng.uniform(-math.pi, math.pi)
            for env in (fast, ref):
                env.world_body.position = (x, y)
                env.world_body.angle = a
            ours = fast.lidar_distances()
            theirs = np.empty(12)
            ref._cast(theirs)
            # pymunk's shapes carry a tiny polygon radius; the edges are otherwise the same.
            assert np.allclose(ours, theirs, atol=0.05)


@pytest.mark.parametrize("vehicle", ["car", "drone"])
def test_fast_env_equals_the_straightforward_reference(vehicle: str) -> None:
    from demo_rl.bench.reference_env import ReferenceCarEnv, ReferenceDroneEnv

    fast_cls, ref_cls = (CarMazeEnv, ReferenceCarEnv) if vehicle == "car" else (DroneMazeEnv, ReferenceDroneEnv)
    f, r = fast_cls(difficulty=0.8), ref_cls(difficulty=0.8)
    of, _ = f.reset(seed=1)
    orf, _ = r.reset(seed=1)
    rng = np.random.default_rng(1)
    assert np.allclose(of, orf, atol=2e-3)
    for _ in range(300):
        a = rng.uniform(-1, 1, size=2)
        sf, sr = f.step(a), r.step(a)
        assert np.allclose(sf[0], sr[0], atol=2e-3) and sf[1:4] == sr[1:4]


def test_unexpected_obstacles_are_seen_but_not_planned() -> None:
    env = CarMazeEnv(map="A", unexpected_obstacles=3)
    env.reset(seed=0)
    assert len(env.unexpected) == 3
    plain = CarMazeEnv(map="A")
    plain.reset(seed=0)
    assert np.array_equal(env.checkpoints, plain.checkpoints)  # the plan ignores them
    assert len(env._arrays.poly_box) == len(plain._arrays.poly_box) + 3  # the lidar sees them


def test_reset_options_change_the_task() -> None:
    env = CarMazeEnv(difficulty=0.0)
    env.reset(seed=0, options={"difficulty": 1.0})
    assert env.config.difficulty == 1.0
    env.reset(seed=0, options={"map": "B"})
    assert env.maze_map is not None and env.maze_map.name == "B"
    with pytest.raises(ConfigError, match="unknown reset option 'speed'"):
        env.reset(options={"speed": 3})


def test_bad_inputs() -> None:
    env = CarMazeEnv(map="A")
    env.reset(seed=0)
    with pytest.raises(InvalidAction, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(InvalidAction):
        env.step(np.array([1.0, 0.0, 0.0]))
    with pytest.raises(ConfigError, match="unknown key 'lidar_rays'"):
        CarMazeEnv(lidar_rays=3)
    with pytest.raises(ConfigError, match="difficulty"):
        gym.make("demo_rl/CarMaze-v0", difficulty=2.0)
    with pytest.raises(MapError):
        CarMazeEnv(map="no-such-map")


def test_render_rgb_array() -> None:
    env = gym.make("demo_rl/DroneMaze-v0", map="D", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (498, 640, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4


def test_lidar_off_zeroes_the_slots() -> None:
    env = CarMazeEnv(map="A", observation={"lidar": False})
    obs, _ = env.reset(seed=0)
    assert np.all(obs[10:] == 0.0)


def test_the_goal_checkpoint_is_only_passed_at_the_goal() -> None:
    m = MazeMap("open", (60.0, 20.0), Pose(5.0, 10.0, 0.0), (55.0, 10.0), ())
    env = CarMazeEnv(map=m)
    env.reset(seed=0)
    k = len(env.checkpoints)
    # A motion ending 2.8 m short of the goal: inside the checkpoint radius (3 m), outside the goal radius (2.5 m).
    env._next_cp = k - 2
    gained = env._advance_checkpoints((40.0, 10.0), (52.2, 10.0))
    assert gained == 1 and env._next_cp == k - 1


def test_the_drone_never_rotates_even_after_a_crash() -> None:
    wall = np.array([[30.0, 0.0], [31.0, 0.0], [31.0, 40.0], [30.0, 40.0]])
    env = DroneMazeEnv(map=MazeMap("wall", (40.0, 40.0), Pose(20.0, 20.0, 0.0), (20.0, 35.0), (wall,)))
    env.reset(seed=0)
    for _ in range(60):
        _, _, _, _, info = env.step(np.array([1.0, 0.3]))
    for _ in range(40):
        env.step(np.zeros(2))
    st = env.vehicle_state()
    assert info["collisions"] >= 1
    assert st["heading"] == 0.0 and st["angular_velocity"] == 0.0
    vx, vy = env.world_body.velocity
    assert st["v_forward"] == pytest.approx(vx) and st["v_lateral"] == pytest.approx(vy)


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_progress_reward_is_potential_based_shaping(cls: type) -> None:
    """With k > 0 the reward gains k × the shrinkage of the remaining path: k × its length at the start over a
    whole successful episode, nothing for driving in a circle, and the paper's reward is unchanged."""
    plain, shaped = cls(map="C"), cls(map="C", progress_reward=0.5)
    plain.reset(seed=3)
    shaped.reset(seed=3)
    start = shaped._remaining_path(shaped._pos)
    assert start == pytest.approx(
        np.hypot(*(shaped.checkpoints[0] - shaped.maze_map.start_xy))
        + np.hypot(*np.diff(shaped.checkpoints, axis=0).T).sum()
    )
    from demo_rl.drivers import make_driver

    driver = make_driver("heuristic", cls.vehicle, shaped)
    driver.reset(shaped)
    obs = shaped._observe()
    extra = 0.0
    for _ in range(3000):
        a = driver.act(obs, shaped)
        _, r0, te0, tr0, _ = plain.step(a)
        obs, r1, te1, tr1, i1 = shaped.step(a)
        assert (te0, tr0) == (te1, tr1)
        extra += r1 - r0
        if te1 or tr1:
            break
    assert i1["success"]
    assert extra == pytest.approx(0.5 * start, rel=1e-6)
    # Going round in a circle near the start pays back (almost) nothing: the potential only depends on position.
    circle = cls(map="C", progress_reward=0.5)
    circle.reset(seed=3)
    p0, total = circle._remaining_path(circle._pos), 0.0
    ref = cls(map="C")
    ref.reset(seed=3)
    for t in range(200):
        a = np.array([0.6, 1.0]) if cls is CarMazeEnv else np.array([np.cos(t / 10), np.sin(t / 10)])
        _, r1, *_ = circle.step(a)
        _, r0, *_ = ref.step(a)
        total += r1 - r0
    assert total == pytest.approx(0.5 * (p0 - circle._remaining_path(circle._pos)), abs=1e-6)


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_stalling_ends_the_episode_only_when_asked(cls: type) -> None:
    """With ``stall_timeout_s`` an idle vehicle's episode ends (terminated, ``stalled``, minus the penalty) once that
    long passes without a checkpoint; a driver that keeps passing checkpoints is never stopped; off by default."""
    idle = cls(map="A", stall_timeout_s=2.0, stall_penalty=4.0)
    ref = cls(map="A", time_limit_s=3.0)
    idle.reset(seed=0)
    ref.reset(seed=0)
    t = 0
    while t < 100:
        t += 1
        _, r, te, tr, info = idle.step(np.zeros(2))
        _, r0, te0, tr0, info0 = ref.step(np.zeros(2))
        if te:
            break
        assert not info["stalled"] and r == pytest.approx(r0)
    assert t == 40 and te and not tr and info["stalled"] and not info["success"]
    assert r == pytest.approx(r0 - 4.0)
    # The reference (no stall limit) runs on until its time limit and never reports a stall.
    for _ in range(100):
        _, _, te0, tr0, info0 = ref.step(np.zeros(2))
        if te0 or tr0:
            break
    assert tr0 and not te0 and not info0["stalled"]
    # The heuristic driver passes a checkpoint at least every 3 s and finishes despite a 3 s limit.
    from demo_rl.drivers import make_driver

    env = cls(map="C", stall_timeout_s=3.0, stall_penalty=4.0)
    obs, _ = env.reset(seed=0)
    driver = make_driver("heuristic", cls.vehicle, env)
    driver.reset(env)
    for _ in range(3000):
        obs, _, te, tr, info = env.step(driver.act(obs, env))
        if te or tr:
            break
    assert info["success"] and not info["stalled"]
    with pytest.raises(ConfigError, match="stall_penalty"):
        cls(map="A", stall_penalty=-1.0)


# On map C: stand 20 steps, drive forward 15, full reverse 30 (through a standstill while braking, then into the
# wall behind), stand 100 (against that wall: the clock reaches 4 s after 80 steps).
_STAND_DRIVE_REVERSE = [[0.0, 0.0]] * 20 + [[1.0, 0.0]] * 15 + [[-1.0, 0.0]] * 30 + [[0.0, 0.0]] * 100


@pytest.mark.parametrize("cls", [CarMazeEnv, DroneMazeEnv])
def test_standstill_time_counts_while_the_vehicle_stands_and_restarts_when_it_moves(cls: type) -> None:
    from demo_rl.envs.config import STANDSTILL_SCALE, STANDSTILL_SPEED

    plain, timed = cls(map="C"), cls(map="C", observation={"standstill_time": True})
    n = plain.observation_space.shape[0]
    assert timed.observation_space.shape == (n + 1,)
    assert timed.observation_layout[-1].name == "standstill_time" and timed.observation_layout[-1].start == n
    assert (timed.observation_space.low[n], timed.observation_space.high[n]) == (0.0, 1.0)
    o1, _ = plain.reset(seed=1)
    o2, _ = timed.reset(seed=1)
    np.testing.assert_array_equal(o2[:n], o1)
    assert o2[n] == 0.0
    clock, speeds = [], []
    for action in _STAND_DRIVE_REVERSE:
        o1, *_ = plain.step(np.array(action))
        o2, *_ = timed.step(np.array(action))
        np.testing.assert_array_equal(o2[:n], o1)  # the same physics and observation otherwise
        assert timed.observation_space.contains(o2)
        clock.append(float(o2[n]))
        speeds.append(float(np.hypot(*timed.world_body.velocity)))
    dt = timed.control_dt
    np.testing.assert_allclose(clock[:20], np.arange(1, 21) * dt / STANDSTILL_SCALE, rtol=1e-6)  # standing
    moving = np.array(speeds) >= STANDSTILL_SPEED
    assert moving[22:35].all() and all(c == 0.0 for c, m in zip(clock, moving, strict=True) if m)  # reset by moving
    braking = [c for c in clock[35:55] if c > 0]  # forward to reverse passes through a short standstill
    assert 0 < len(braking) <= 5 and clock[55] == 0.0
    assert clock[-1] == 1.0 and 0.0 < clock[-30] < 1.0  # stopped by the wall: counts up and saturates at 1
    o2, _ = timed.reset(seed=2)
    assert o2[n] == 0.0


def test_the_standstill_clock_hold_keeps_counting_through_short_moves() -> None:
    from demo_rl.envs.config import STANDSTILL_SPEED, VELOCITY_SCALE, StandstillClock

    still, moving = np.zeros(2, np.float32), np.array([STANDSTILL_SPEED / VELOCITY_SCALE * 1.01, 0.0], np.float32)
    script = [still] * 5 + [moving] * 2 + [still] * 3 + [moving] * 3 + [still] * 2
    held, plain = StandstillClock(0.05, hold=0.15, scale=1.0), StandstillClock(0.05)
    counts, plain_counts = [], []
    for v in script:
        held.advance(v)
        plain.advance(v)
        counts.append(held.steps)
        plain_counts.append(plain.steps)
    # two moving steps (fewer than hold's three) count on; the third in a row restarts the count
    assert counts == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 0, 1, 2]
    assert plain_counts == [1, 2, 3, 4, 5, 0, 0, 1, 2, 3, 0, 0, 0, 1, 2]  # hold 0: every moving step restarts it
    assert held.value == pytest.approx(2 * 0.05 / 1.0) and plain.value == pytest.approx(2 * 0.05 / 4.0)
    held.steps = 1000
    assert held.value == 1.0  # clipped
    held.reset()
    assert (held.steps, held.value) == (0, 0.0)


def test_the_env_counts_its_standstill_clock_with_hold_and_scale() -> None:
    from demo_rl.envs.config import StandstillClock

    plain, held = (
        CarMazeEnv(map="C", observation={"standstill_time": True}),
        CarMazeEnv(map="C", observation={"standstill_time": True, "standstill_hold": 1.0, "standstill_scale": 8.0}),
    )
    n = held.observation_space.shape[0] - 1
    assert held.observation_layout[-1].scale == 8.0 and "less than 1 s" in held.observation_layout[-1].description
    o_plain, _ = plain.reset(seed=1)
    obs, _ = held.reset(seed=1)
    clock, seen, seen_plain = StandstillClock(held.control_dt, 1.0, 8.0), [], []
    for action in _STAND_DRIVE_REVERSE:
        obs, *_ = held.step(np.array(action))
        o_plain, *_ = plain.step(np.array(action))
        np.testing.assert_array_equal(obs[:n], o_plain[:n])  # the clock's settings change only its slot
        clock.advance(obs[2 * held.config.n_checkpoints : 2 * held.config.n_checkpoints + 2])
        assert obs[n] == np.float32(clock.value)
        seen.append(float(obs[n]))
        seen_plain.append(float(o_plain[n]))
    # the 15-step drive forward is shorter than the 1 s hold: the held clock counts straight through it
    assert all(b > a for a, b in itertools.pairwise(seen[:36])) and 0.0 in seen_plain[20:35]
    assert seen[-1] < 1.0 == seen_plain[-1]  # on the scale of 8 s it has not saturated yet


@pytest.mark.parametrize(
    "settings", [{"standstill_hold": 0.5}, {"standstill_scale": 8.0}, {"standstill_time": True, "standstill_hold": -1}]
)
def test_standstill_clock_settings_are_checked(settings: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match="standstill_"):
        CarMazeEnv(map="C", observation=settings)
    with pytest.raises(ConfigError, match="standstill_scale"):
        CarMazeEnv(map="C", observation={"standstill_time": True, "standstill_scale": float("nan")})
    with pytest.raises(ConfigError, match="standstill_scale must be a positive"):
        CarMazeEnv(map="C", observation={"standstill_time": True, "standstill_scale": 0.0})
    with pytest.raises(ConfigError, match="unknown key 'previous_action'"):
        CarMazeEnv(map="C", observation={"previous_action": True})
