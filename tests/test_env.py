"""The single Gymnasium env: API checks, determinism, bad input, pickling, finiteness."""

import copy
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import truck_env
from truck_env import TruckTrailerEnv

MODES = ["steer", "setpoint", "hitch", "residual"]
DYNAMICS = ["paper", "kinematic"]


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(mode, dynamics):
    env = gym.make(truck_env.ENV_ID, action_mode=mode, dynamics=dynamics)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_make_without_import_prefix():
    env = gym.make("truck_env:truck_env/TruckTrailer-v0")
    assert isinstance(env.unwrapped, TruckTrailerEnv)


def test_spaces():
    env = TruckTrailerEnv()
    assert env.action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    assert env.observation_space.shape == (4,)
    assert env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (4,)
    assert set(info) >= {"x", "y", "alpha", "beta", "outcome", "steps"}
    assert info["outcome"] == "running"


def _trajectory(env, seed, n=400, action_seed=0):
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [obs.tobytes()]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, (1,)).astype(np.float32))
        out.append((obs.tobytes(), r, term, trunc, info["outcome"]))
        if term or trunc:
            obs, info = env.reset()
            out.append(obs.tobytes())
    return out


@pytest.mark.parametrize("mode", ["steer", "hitch"])
def test_same_seed_same_trajectory_bit_for_bit(mode):
    a = _trajectory(TruckTrailerEnv(action_mode=mode), seed=42)
    b = _trajectory(TruckTrailerEnv(action_mode=mode), seed=42)
    assert a == b
    c = _trajectory(TruckTrailerEnv(action_mode=mode), seed=43)
    assert a != c


def test_reset_seed_reproduces_start_and_unseeded_reset_moves_on():
    env = TruckTrailerEnv()
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset()
    o3, _ = env.reset(seed=5)
    assert np.array_equal(o1, o3)
    assert not np.array_equal(o1, o2)


def test_exact_state_and_paper_step_by_hand():
    env = TruckTrailerEnv(dynamics="paper")
    obs, info = env.reset(options={"state": (10.0, 50.0, 30.0, 20.0)})
    got = (info["x"], info["y"], info["alpha"], info["beta"])
    np.testing.assert_allclose(got, (10.0, 50.0, 30.0, 20.0), rtol=0, atol=1e-12)
    theta = 10.0
    _, _, _, _, info = env.step(np.array([theta / 30.0], np.float32))
    r = math.radians
    th = float(np.float32(theta / 30.0)) * 30.0  # the float32 action, scaled
    d_c = -math.cos(r(th))
    d_t = d_c * math.cos(r(20))
    assert abs(info["x"] - (10 + d_t * math.sin(r(30)))) < 1e-12
    assert abs(info["y"] - (50 + d_t * math.cos(r(30)))) < 1e-12
    alpha = 30 - math.degrees(math.asin(d_c * math.sin(r(20)) / 8))
    beta = 20 - math.degrees(math.asin(-math.sin(r(th)) / 2))
    assert abs(info["alpha"] - alpha) < 1e-12
    assert abs(info["beta"] - beta) < 1e-12


def test_observation_normalisation():
    env = TruckTrailerEnv()
    obs, _ = env.reset(options={"state": (-50.0, 150.0, 90.0, -45.0)})
    np.testing.assert_allclose(obs, [-0.5, 0.0, 0.5, -0.5], atol=1e-7)


def test_straight_back_docks_with_success_and_bonus():
    env = TruckTrailerEnv()
    env.reset(options={"state": (0.0, 20.5, 0.0, 0.0)})
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and not trunc
    assert info["outcome"] == "docked" and bool(info["is_success"]) is True
    assert info["y"] == 0.0 and steps == 21
    # Shaping telescopes: return = phi(dock) - phi(start) + 10 = 0 + 0.205 + 10.
    assert abs(total - (10 + 0.205)) < 1e-9


def test_jackknife_ends_the_episode_without_success():
    env = TruckTrailerEnv()
    env.reset(options={"state": (0.0, 150.0, 0.0, 80.0)})
    for _ in range(10):
        _, r, term, trunc, info = env.step(np.ones(1, np.float32))
        if term:
            break
    assert info["outcome"] == "jackknifed" and bool(info["is_success"]) is False


def test_truncation_at_the_step_limit():
    env = TruckTrailerEnv(max_episode_steps=3)
    env.reset(options={"state": (0.0, 200.0, 0.0, 0.0)})
    for _ in range(3):
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert trunc and not term and info["outcome"] == "truncated" and info["steps"] == 3
    assert bool(info["is_success"]) is False
    # Gymnasium's own TimeLimit from make() truncates too.
    env = gym.make(truck_env.ENV_ID, max_episode_steps=7)
    env.reset(options={"state": (0.0, 200.0, 0.0, 0.0)})
    for _ in range(7):
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert trunc and not term and info["steps"] == 7


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(bad):
    env = TruckTrailerEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([bad], np.float32))


@pytest.mark.parametrize("bad", [np.zeros(2), np.zeros((1, 1)), np.zeros(0)])
def test_wrong_action_shape_raises_naming_the_shape(bad):
    env = TruckTrailerEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(1,\)"):
        env.step(bad)


def test_non_numeric_action_raises_type_error():
    env = TruckTrailerEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action"):
        env.step("left")


def test_out_of_range_action_is_clipped():
    a, b = TruckTrailerEnv(), TruckTrailerEnv()
    for e in (a, b):
        e.reset(options={"state": (0.0, 100.0, 0.0, 0.0)})
    oa = a.step(np.array([5.0]))[0]
    ob = b.step(np.array([1.0]))[0]
    assert np.array_equal(oa, ob)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        TruckTrailerEnv().step(np.zeros(1, np.float32))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"params": {"v": 0.0}}, "v"),
        ({"params": {"v": -1.0}}, "v"),
        ({"params": {"cab_length": 0.0}}, "cab_length"),
        ({"params": {"trailer_length": -8.0}}, "trailer_length"),
        ({"params": {"trailer_length": float("nan")}}, "trailer_length"),
        ({"params": {"wheelbase": 3.0}}, "wheelbase"),
        ({"tol_x": -1.0}, "tol_x"),
        ({"tol_alpha": -0.1}, "tol_alpha"),
        ({"action_mode": "drive"}, "action_mode"),
        ({"dynamics": "bicycle"}, "dynamics"),
        ({"tolerance": "loose"}, "tolerance"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"y_max": 0.0}, "y_max"),
        ({"render_mode": "ansi"}, "render_mode"),
    ],
)
def test_invalid_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        TruckTrailerEnv(**kwargs)


def test_wrong_types_raise_type_error():
    with pytest.raises(TypeError, match="params"):
        TruckTrailerEnv(params=3)
    with pytest.raises(TypeError, match="params.v"):
        TruckTrailerEnv(params={"v": "fast"})
    with pytest.raises(TypeError, match="max_episode_steps"):
        TruckTrailerEnv(max_episode_steps=10.5)


@pytest.mark.parametrize(
    ("state", "field"),
    [
        ((150.0, 100.0, 0.0, 0.0), "x"),
        ((0.0, 0.0, 0.0, 0.0), "y"),
        ((0.0, 400.0, 0.0, 0.0), "y"),
        ((0.0, 100.0, 200.0, 0.0), "alpha"),
        ((0.0, 100.0, 0.0, 95.0), "beta"),
        ((float("nan"), 100.0, 0.0, 0.0), "x"),
    ],
)
def test_initial_state_outside_the_workspace_raises(state, field):
    env = TruckTrailerEnv()
    with pytest.raises(ValueError, match=rf"\b{field}\b.*allowed"):
        env.reset(options={"state": state})


def test_bad_reset_options():
    env = TruckTrailerEnv()
    with pytest.raises(ValueError, match="4 values"):
        env.reset(options={"state": (1.0, 2.0)})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"begin": (0, 100, 0, 0)})
    # "start" is a box (or its name), not a state.
    with pytest.raises(TypeError, match="options.start must be 'random', 'hard' or a mapping"):
        env.reset(options={"start": (0, 100, 0, 0)})


@pytest.mark.parametrize("clone", [pickle.dumps, copy.deepcopy], ids=["pickle", "deepcopy"])
@pytest.mark.parametrize("mode", ["steer", "hitch"])
def test_pickle_and_deepcopy_mid_episode_continue_identically(clone, mode):
    env = TruckTrailerEnv(action_mode=mode)
    env.reset(seed=11)
    for _ in range(5):
        env.step(np.array([0.3], np.float32))
    twin = pickle.loads(clone(env)) if clone is pickle.dumps else clone(env)
    rng = np.random.default_rng(1)
    for _ in range(300):
        a = rng.uniform(-1, 1, (1,)).astype(np.float32)
        r1, r2 = env.step(a), twin.step(a)
        assert r1[0].tobytes() == r2[0].tobytes() and r1[1:4] == r2[1:4] and r1[4] == r2[4]
        if r1[2] or r1[3]:
            o1, _ = env.reset()
            o2, _ = twin.reset()
            assert np.array_equal(o1, o2)


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("mode", MODES)
def test_random_rollout_of_10000_steps_stays_finite(mode, dynamics):
    env = TruckTrailerEnv(action_mode=mode, dynamics=dynamics)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(10_000):
        obs, r, term, trunc, info = env.step(rng.uniform(-1.5, 1.5, (1,)))
        assert np.all(np.isfinite(obs)) and math.isfinite(r)
        assert all(math.isfinite(info[k]) for k in ("x", "y", "alpha", "beta"))
        assert -180.0 < info["alpha"] <= 180.0
        assert env.observation_space.contains(obs)
        if term or trunc:
            env.reset()


def test_rgb_array_render_shows_the_rig():
    env = TruckTrailerEnv(render_mode="rgb_array")
    env.reset(options={"state": (-60.0, 150.0, 0.0, 0.0)})
    for _ in range(20):
        env.step(np.zeros(1, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    from truck_env.render import PATH_COLOR, TRAILER_COLOR

    trailer = np.all(frame == np.array(TRAILER_COLOR, np.uint8), axis=2)
    path = np.all(frame == np.array(PATH_COLOR, np.uint8), axis=2)
    assert trailer.any() and path.any()
    cols = np.nonzero(trailer)[1]
    assert cols.mean() < frame.shape[1] / 2  # the rig is on the left
