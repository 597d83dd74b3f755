"""Property tests (hypothesis, derandomized: CI sees the same examples every run).

For any valid parameters, dynamics, action mode, seed or legal start state, and action
sequence:
- observations and rewards are finite, observations inside the space, ``info`` angles wrapped,
  the outcome ``running`` until the end and then exactly one of the five endings;
- the same seed gives the same trajectory; a pickled env continues identically;
- the native vector env equals ``SyncVectorEnv`` over single envs, bit for bit;
- ``setpoint`` with ``FLCTPolicy`` equals ``steer`` with ``CascadedFuzzyPolicy`` (same
  outcome and step count, states equal to within the float32 rounding of observations and
  actions, which the two loops apply at different points);
- the fuzzy controllers' outputs are finite and inside their output ranges for any input;
- with any valid options (``start`` box, ``randomize`` ranges, ``obs_noise``, ``steer_rate``)
  all of the above still hold (the env kwargs draw them), and besides: the start lies in its
  box, the drawn rig in its ranges (and in ``info``), the applied steering moves at most
  ``steer_rate`` per step, and ``info`` is the same with or without the noise.
"""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from truck_env import TruckTrailerEnv
from truck_env.fuzzy import FuzzyController
from truck_env.policies import CascadedFuzzyPolicy, FLCTPolicy

SETTINGS = settings(
    max_examples=100,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
ENDINGS = {"docked", "missed", "jackknifed", "out_of_bounds", "truncated"}


@st.composite
def params(draw):
    cab = draw(st.floats(1e-3, 50.0))
    v = cab * draw(st.floats(1e-3, 1.0))
    trailer = draw(st.floats(1e-3, 50.0))
    return {"v": v, "cab_length": cab, "trailer_length": trailer}


LIMITS = {"x": (-100.0, 100.0), "y": (1e-6, 300.0), "alpha": (-180.0, 180.0), "beta": (-90.0, 90.0)}


@st.composite
def start_boxes(draw):
    kind = draw(st.sampled_from(["random", "hard", "box"]))
    if kind != "box":
        return kind
    box = {}
    for k, (lo, hi) in LIMITS.items():
        if draw(st.booleans()):
            a, b = sorted((draw(st.floats(lo, hi)), draw(st.floats(lo, hi))))
            box[k] = (a, b)
    return box


@st.composite
def randomize_ranges(draw, p):
    """Ranges that keep ``0 < v <= cab_length`` for every draw, given the fixed ``p``."""
    p = p or {"v": 1.0, "cab_length": 2.0, "trailer_length": 8.0}
    out = {}
    cab_lo = p["cab_length"]
    if draw(st.booleans()):
        cab_lo = draw(st.floats(p["v"], 50.0))
        out["cab_length"] = (cab_lo, cab_lo * draw(st.floats(1.0, 3.0)))
    if draw(st.booleans()):
        v_hi = cab_lo * draw(st.floats(1e-3, 1.0))
        out["v"] = (v_hi * draw(st.floats(1e-3, 1.0)), v_hi)
    if draw(st.booleans()):
        t_lo = draw(st.floats(1e-3, 50.0))
        out["trailer_length"] = (t_lo, t_lo * draw(st.floats(1.0, 3.0)))
    return out or None


sigmas = st.floats(0.0, 20.0)
noise = st.one_of(
    st.none(),
    sigmas,
    st.tuples(sigmas, sigmas, sigmas, sigmas),
    st.dictionaries(st.sampled_from(["x", "y", "alpha", "beta"]), sigmas),
)


@st.composite
def env_kwargs(draw):
    p = draw(st.one_of(st.none(), params()))
    kw = {
        "action_mode": draw(st.sampled_from(["steer", "setpoint", "hitch"])),
        "dynamics": draw(st.sampled_from(["paper", "kinematic"])),
        "params": p,
        "max_episode_steps": draw(st.integers(1, 150)),
    }
    # The options, each on in about half the examples.
    if draw(st.booleans()):
        kw["start"] = draw(start_boxes())
    if draw(st.booleans()):
        kw["randomize"] = draw(randomize_ranges(p))
    if draw(st.booleans()):
        kw["obs_noise"] = draw(noise)
    if draw(st.booleans()):
        kw["steer_rate"] = draw(st.floats(1e-3, 60.0))
    return kw


start_states = st.tuples(
    st.floats(-100, 100),
    st.floats(1e-6, 300),
    st.floats(-180, 180),
    st.floats(-90, 90),
)
action_values = st.one_of(
    st.floats(-1, 1, width=32),
    st.floats(-1e30, 1e30),
    st.sampled_from([-1.0, 1.0, 0.0]),
)
action_lists = st.lists(action_values, min_size=1, max_size=150)


def check_step(env, obs, reward, terminated, truncated, info):
    assert env.observation_space.contains(obs), obs
    assert np.all(np.isfinite(obs))
    assert np.isfinite(reward)
    for k in ("x", "y", "alpha", "beta"):
        assert np.isfinite(info[k]), info
    assert -180.0 < info["alpha"] <= 180.0, info
    if terminated or truncated:
        assert info["outcome"] in ENDINGS
        assert terminated == (info["outcome"] != "truncated")
        assert truncated == (info["outcome"] == "truncated")
        assert "is_success" in info and info["is_success"] == (info["outcome"] == "docked")
    else:
        assert info["outcome"] == "running"


@SETTINGS
@given(kw=env_kwargs(), start=st.one_of(st.none(), start_states), actions=action_lists)
def test_any_episode_stays_finite_and_ends_once(kw, start, actions):
    env = TruckTrailerEnv(**kw)
    options = None if start is None else {"state": start}
    obs, info = env.reset(seed=0, options=options)
    assert np.all(np.isfinite(obs)) and info["outcome"] == "running"
    if start is None:
        box = env.config.start
        for k, (lo, hi) in zip(("x", "y", "alpha", "beta"), box, strict=True):
            assert lo - 1e-9 <= info[k] <= hi + 1e-9, (k, info[k], box)
    rnd = kw.get("randomize")
    rig = {k: info[k] for k in ("v", "cab_length", "trailer_length")} if rnd else None
    if rnd:
        for k, (lo, hi) in rnd.items():
            assert lo <= info[k] <= hi
    rate = kw.get("steer_rate")
    prev = 0.0
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        check_step(env, obs, reward, terminated, truncated, info)
        theta = env._core.last_theta
        assert abs(theta) <= 30.0
        if rate is not None:
            assert abs(theta - prev) <= rate * (1 + 1e-12), (theta, prev, rate)
        prev = theta
        if rig is not None:
            assert {k: info[k] for k in rig} == rig
        if terminated or truncated:
            with pytest.raises(RuntimeError):
                env.step(np.array([0.0], dtype=np.float32))
            break
        assert info["steps"] < env.max_episode_steps


def _trajectory(env, seed, actions, episodes=2):
    out = []
    obs, _ = env.reset(seed=seed)
    out.append(obs)
    k = 0
    for _ in range(episodes):
        while True:
            r = env.step(np.array([actions[k % len(actions)]], dtype=np.float32))
            k += 1
            out.append((r[0], r[1], r[2], r[3], r[4]["outcome"]))
            if r[2] or r[3]:
                out.append(env.reset()[0])
                break
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            for u, v in zip(x, y, strict=True):
                np.testing.assert_array_equal(u, v)


@SETTINGS
@given(kw=env_kwargs(), seed=st.integers(0, 2**64), actions=action_lists)
def test_same_seed_same_trajectory(kw, seed, actions):
    kw = {**kw, "max_episode_steps": min(kw["max_episode_steps"], 60)}
    _same(
        _trajectory(TruckTrailerEnv(**kw), seed, actions),
        _trajectory(TruckTrailerEnv(**kw), seed, actions),
    )


@SETTINGS
@given(
    kw=env_kwargs(),
    seed=st.integers(0, 2**32),
    k=st.integers(0, 100),
    actions=action_lists,
)
def test_pickled_env_continues_identically(kw, seed, k, actions):
    env = TruckTrailerEnv(**kw)
    env.reset(seed=seed)
    for i in range(k):
        r = env.step(np.array([actions[i % len(actions)]], dtype=np.float32))
        if r[2] or r[3]:
            env.reset()
    clone = pickle.loads(pickle.dumps(env))
    for i in range(100):
        a = np.array([actions[(i * 3) % len(actions)]], dtype=np.float32)
        ra, rb = env.step(a), clone.step(a)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:] == rb[1:]
        if ra[2] or ra[3]:
            np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])


@SETTINGS
@given(
    kw=env_kwargs(),
    n=st.integers(1, 5),
    seed=st.integers(0, 2**32),
    data=st.data(),
)
def test_vector_env_equals_sync_vector_env(kw, n, seed, data):
    vector = pytest.importorskip("truck_env.vector")
    kw = {**kw, "max_episode_steps": min(kw["max_episode_steps"], 40)}
    steps = data.draw(st.integers(1, 100))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32)))
    actions = rng.uniform(-1.5, 1.5, size=(steps, n, 1)).astype(np.float32)
    vec = vector.TruckTrailerVectorEnv(n, **kw)
    ref = gym.vector.SyncVectorEnv([lambda: TruckTrailerEnv(**kw)] * n)
    ov, iv = vec.reset(seed=seed)
    orf, irf = ref.reset(seed=seed)
    np.testing.assert_array_equal(ov, orf)
    for a in actions:
        rv, rr = vec.step(a), ref.step(a)
        for u, v in zip(rv[:4], rr[:4], strict=True):
            np.testing.assert_array_equal(u, v)
        assert list(rv[4]["outcome"]) == list(rr[4]["outcome"])
        keys = ("x", "y", "alpha", "beta", "steps")
        if kw.get("randomize"):
            keys += ("v", "cab_length", "trailer_length")
        for key in keys:
            np.testing.assert_array_equal(rv[4][key], rr[4][key])


@SETTINGS
@given(kw=env_kwargs(), seed=st.integers(0, 2**32), actions=action_lists, sigma=noise)
def test_noise_changes_only_the_observations(kw, seed, actions, sigma):
    kw = {**kw, "obs_noise": None}
    clean, noisy = TruckTrailerEnv(**kw), TruckTrailerEnv(**{**kw, "obs_noise": sigma})
    (oc, ic), (on, inn) = clean.reset(seed=seed), noisy.reset(seed=seed)
    assert ic == inn
    if noisy.config.obs_noise == (0.0,) * 4:
        np.testing.assert_array_equal(oc, on)
    for a in actions:
        a = np.array([a], dtype=np.float32)
        rc, rn = clean.step(a), noisy.step(a)
        assert rc[1:] == rn[1:]
        assert noisy.observation_space.contains(rn[0])
        if rc[2] or rc[3]:
            break


@settings(SETTINGS, max_examples=60)
@given(
    dynamics=st.sampled_from(["paper", "kinematic"]),
    seed=st.integers(0, 2**32),
    start=st.one_of(st.none(), start_states),
)
def test_setpoint_with_flct_equals_steer_with_cascade(dynamics, seed, start):
    flc_t, cascade = FLCTPolicy(), CascadedFuzzyPolicy()
    a = TruckTrailerEnv(action_mode="setpoint", dynamics=dynamics, max_episode_steps=400)
    b = TruckTrailerEnv(action_mode="steer", dynamics=dynamics, max_episode_steps=400)
    options = None if start is None else {"state": start}
    oa, ia = a.reset(seed=seed, options=options)
    ob, ib = b.reset(seed=seed, options=options)
    np.testing.assert_array_equal(oa, ob)
    while True:
        oa, _, ta, ua, ia = a.step(flc_t.predict(oa)[0])
        ob, _, tb, ub, ib = b.step(cascade.predict(ob)[0])
        # The loops round to float32 at different points (the inner FLC_C of setpoint sees
        # the exact beta, the cascade the observation's): states agree closely, not bitwise.
        for k in ("x", "y", "alpha", "beta"):
            assert abs(ia[k] - ib[k]) < 0.1, (k, ia, ib)
        assert (ta, ua) == (tb, ub), (ia, ib)
        if ta or ua:
            break
    assert ia["outcome"] == ib["outcome"] and ia["steps"] == ib["steps"]


finite_inputs = st.one_of(
    st.floats(-300, 300),
    st.floats(allow_nan=False),  # includes +-inf and +-1.8e308
)


@SETTINGS
@given(x=finite_inputs, alpha=finite_inputs, gamma=finite_inputs)
def test_fuzzy_outputs_in_range_for_any_input(x, alpha, gamma):
    t, c = FuzzyController.default("flc_t"), FuzzyController.default("flc_c")
    v, fired = t.infer(x=x, alpha=alpha, return_fired=True)
    lo, hi = t.output_range
    assert fired and np.isfinite(v) and lo <= v <= hi
    v, fired = c.infer(gamma, return_fired=True)
    lo, hi = c.output_range
    assert fired and np.isfinite(v) and lo <= v <= hi
    # Batched inference gives the same numbers as one at a time.
    vb = t.infer(x=np.array([x, 0.0]), alpha=np.array([alpha, 0.0]))
    assert vb[0] == t.infer(x=x, alpha=alpha)


def test_fuzzy_nan_input_is_an_error():
    t = FuzzyController.default("flc_t")
    with pytest.raises(ValueError, match="NaN"):
        t.infer(x=float("nan"), alpha=0.0)
