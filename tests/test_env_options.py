"""The env options ``start``, ``randomize``, ``obs_noise`` and ``steer_rate``: in the single env,
the native vector env (every ``make_vec`` mode), the SB3 adapter and the evaluation runner
(fused, vector and single backends), bit for bit alike for a seed."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from truck_env import TruckTrailerEnv, TruckTrailerVectorEnv
from truck_env.benchmark import make_suite, resolve_policies
from truck_env.benchmark.runner import evaluate, run_episodes
from truck_env.config import START_BOXES

RANDOMIZE = {"v": (0.8, 1.2), "cab_length": (1.5, 2.5), "trailer_length": (6.0, 10.0)}
NOISE = {"x": 2.0, "y": 3.0, "alpha": 4.0, "beta": 1.5}
#: Each option alone, then all together (with setpoint mode and the kinematic model).
OPTIONS = {
    "start-hard": {"start": "hard"},
    "start-box": {"start": {"x": (-10.0, 10.0), "beta": (0.0, 5.0)}},
    "randomize": {"randomize": RANDOMIZE},
    "obs_noise": {"obs_noise": NOISE},
    "steer_rate": {"steer_rate": 3.0},
    "all": {
        "start": "hard",
        "randomize": RANDOMIZE,
        "obs_noise": 1.0,
        "steer_rate": 2.0,
        "action_mode": "setpoint",
        "dynamics": "kinematic",
    },
}
IDS = list(OPTIONS)
SHORT = 60  # a short step limit, so that every run sees several episode ends


def _actions(t: int, n: int = 1) -> np.ndarray:
    return np.array([[np.sin(0.37 * t + 1.3 * i) * 1.2] for i in range(n)], dtype=np.float32)


def _single_run(env, seed, steps):
    """Observations, rewards, flags and infos of ``steps`` steps, reset whenever an episode
    ends (as a vector env's sub-env would be)."""
    return [env.reset(seed=seed), *_single_run_continue(env, steps)]


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert len(x) == len(y)
        for u, v in zip(x, y, strict=True):
            if isinstance(u, dict):
                assert u.keys() == v.keys()
                for k in u:
                    np.testing.assert_array_equal(u[k], v[k])
            else:
                np.testing.assert_array_equal(u, v)


# ------------------------------------------------------------------------------ seeds


@pytest.mark.parametrize("name", IDS)
def test_same_seed_same_trajectory_single(name):
    kw = dict(OPTIONS[name], max_episode_steps=SHORT)
    _assert_same(
        _single_run(TruckTrailerEnv(**kw), 7, 300), _single_run(TruckTrailerEnv(**kw), 7, 300)
    )
    # Through gymnasium.make too.
    _assert_same(
        _single_run(gym.make("truck_env/TruckTrailer-v0", **kw), 7, 100),
        _single_run(TruckTrailerEnv(**kw), 7, 100),
    )


@pytest.mark.parametrize("name", IDS)
@pytest.mark.parametrize("autoreset", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_sub_env_is_the_single_env(name, autoreset):
    kw = dict(OPTIONS[name], max_episode_steps=SHORT)
    n, seed, steps = 4, 11, 250
    vec = TruckTrailerVectorEnv(n, autoreset_mode=autoreset, **kw)
    singles = [TruckTrailerEnv(**kw) for _ in range(n)]
    obs, infos = vec.reset(seed=seed)
    for i, e in enumerate(singles):
        o, info = e.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
        for k, v in info.items():
            assert infos[k][i] == v, k
    pending = [False] * n
    for t in range(steps):
        acts = _actions(t, n)
        obs, rew, term, trunc, infos = vec.step(acts)
        for i, e in enumerate(singles):
            if autoreset == AutoresetMode.NEXT_STEP and pending[i]:
                o, info = e.reset()
                pending[i] = False
                np.testing.assert_array_equal(obs[i], o)
                assert rew[i] == 0.0
                for k, v in info.items():
                    assert infos[k][i] == v, (k, t)
                continue
            o, r, te, tr, info = e.step(acts[i])
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            if te or tr:
                if autoreset == AutoresetMode.SAME_STEP:
                    np.testing.assert_array_equal(infos["final_obs"][i], o)
                    fin = infos["final_info"]
                    for k, v in info.items():
                        assert fin[k][i] == v, (k, t)
                    o, info = e.reset()
                else:
                    pending[i] = True
            np.testing.assert_array_equal(obs[i], o)
            for k, v in info.items():
                if k != "is_success":
                    assert infos[k][i] == v, (k, t)


@pytest.mark.parametrize("name", ["randomize", "obs_noise", "all"])
def test_make_vec_modes_give_identical_episodes(name):
    kw = dict(OPTIONS[name], max_episode_steps=SHORT)
    for autoreset in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        runs = []
        for mode in ("vector_entry_point", "sync", "async"):
            if mode == "vector_entry_point":
                v = gym.make_vec("truck_env/TruckTrailer-v0", num_envs=3, vectorization_mode=mode,
                                 autoreset_mode=autoreset, **kw)  # fmt: skip
            else:
                v = gym.make_vec("truck_env/TruckTrailer-v0", num_envs=3, vectorization_mode=mode,
                                 vector_kwargs={"autoreset_mode": autoreset}, **kw)  # fmt: skip
            obs, info = v.reset(seed=3)
            run = [(obs, info["x"], info.get("trailer_length"))]
            for t in range(150):
                obs, r, te, tr, info = v.step(_actions(t, 3))
                fin = info.get("final_info", {})
                run.append((obs, r, te, tr, info["x"], info.get("trailer_length"),
                            fin.get("x"), fin.get("trailer_length")))  # fmt: skip
            v.close()
            runs.append(run)
        for other in runs[1:]:
            for a, b in zip(runs[0], other, strict=True):
                for u, w in zip(a, b, strict=True):
                    if u is None or w is None:
                        assert u is None and w is None
                    else:
                        np.testing.assert_array_equal(u, w)


@pytest.mark.parametrize("name", IDS)
def test_sb3_adapter_equals_dummy_vec_env(name):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

    kw = dict(OPTIONS[name], max_episode_steps=SHORT)
    n = 3
    ours = TruckTrailerVecEnv(n, **kw)
    ref = DummyVecEnv([lambda: TruckTrailerEnv(**kw)] * n)
    ours.seed(5)
    ref.seed(5)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    assert ours.reset_infos == ref.reset_infos
    for t in range(200):
        a = _actions(t, n)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for x, y in zip(i1, i2, strict=True):
            assert x.keys() == y.keys()
            for k in x:
                np.testing.assert_array_equal(x[k], y[k])
        assert ours.reset_infos == ref.reset_infos


@pytest.mark.parametrize("name", IDS)
def test_pickle_and_deepcopy_keep_the_options_mid_episode(name):
    kw = dict(OPTIONS[name], max_episode_steps=SHORT)
    env = TruckTrailerEnv(**kw)
    vec = TruckTrailerVectorEnv(3, autoreset_mode=AutoresetMode.SAME_STEP, **kw)
    env.reset(seed=2)
    vec.reset(seed=2)
    for t in range(25):
        if any(env.step(_actions(t)[0])[2:4]):
            env.reset()
        vec.step(_actions(t, 3))
    for make in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        clone = make(env)
        _assert_same(_single_run_continue(env, 120), _single_run_continue(clone, 120))
    for make in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        clone = make(vec)
        for t in range(120):
            ra, rb = vec.step(_actions(t, 3)), clone.step(_actions(t, 3))
            for u, w in zip(ra[:4], rb[:4], strict=True):
                np.testing.assert_array_equal(u, w)
            for k in ("x", "alpha", "trailer_length"):
                if k in ra[4]:
                    np.testing.assert_array_equal(ra[4][k], rb[4][k])


def _single_run_continue(env, steps):
    """``_single_run`` from the env's current state, without a first reset."""
    out = []
    for t in range(steps):
        obs, r, term, trunc, info = env.step(_actions(t)[0])
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            out.append(env.reset())
    return out


def test_gymnasium_and_sb3_check_env_with_options():
    from gymnasium.utils.env_checker import check_env

    kw = OPTIONS["all"]
    check_env(TruckTrailerEnv(**kw), skip_render_check=True)
    check_env(gym.make("truck_env/TruckTrailer-v0", **kw).unwrapped, skip_render_check=True)
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(TruckTrailerEnv(**kw))


# ------------------------------------------------------------------------------ start


def _starts(env, n, seed=0, options=None):
    env.reset(seed=seed)
    return np.array(
        [[env.reset(options=options)[1][k] for k in ("x", "y", "alpha", "beta")] for _ in range(n)]
    )


def test_hard_start_draws_inside_the_hard_box_and_differs_from_random():
    hard = _starts(TruckTrailerEnv(start="hard"), 2000)
    rnd = _starts(TruckTrailerEnv(), 2000)
    for k, (lo, hi) in enumerate(START_BOXES["hard"]):
        assert np.all((hard[:, k] >= lo - 1e-9) & (hard[:, k] <= hi + 1e-9)), k
    for k, (lo, hi) in enumerate(START_BOXES["random"]):
        assert np.all((rnd[:, k] >= lo - 1e-9) & (rnd[:, k] <= hi + 1e-9)), k
    # The hard box is wider in every component: a good share of draws lies outside random's.
    assert np.mean(hard[:, 1] < 100) > 0.3  # y in [40, 200] vs [100, 200]
    assert np.mean(np.abs(hard[:, 3]) > 30) > 0.2  # beta +-45 vs +-30
    assert hard[:, 0].std() > rnd[:, 0].std() * 1.1
    # The default is exactly today's box: same seed, same starts as start="random".
    np.testing.assert_array_equal(rnd, _starts(TruckTrailerEnv(start="random"), 2000))


def test_start_mapping_takes_random_intervals_for_missing_keys():
    box = {"x": (5.0, 6.0), "alpha": (-1.0, 1.0)}
    s = _starts(TruckTrailerEnv(start=box), 500)
    assert np.all((s[:, 0] >= 5) & (s[:, 0] <= 6))
    assert np.all((s[:, 2] >= -1) & (s[:, 2] <= 1))
    assert np.all((s[:, 1] >= 100) & (s[:, 1] <= 200))
    assert np.all(np.abs(s[:, 3]) <= 30 + 1e-9)
    assert s[:, 1].std() > 20  # y still spread over [100, 200]


def test_reset_option_start_changes_only_that_episode():
    env = TruckTrailerEnv(max_episode_steps=5)
    env.reset(seed=4)
    box = {"x": (1.0, 2.0), "y": (10.0, 11.0)}
    _, info = env.reset(options={"start": box})
    assert 1 <= info["x"] <= 2 and 10 <= info["y"] <= 11
    _, info = env.reset(options={"start": "hard"})
    assert 40 <= info["y"] <= 200
    later = _starts(env, 300)
    assert np.all((later[:, 1] >= 100) & (later[:, 1] <= 200))  # the constructor's box again
    assert np.mean(np.abs(later[:, 0]) > 2) > 0.9
    # Vector env: every sub-env's new episode from the box; autoresets from the constructor's.
    vec = TruckTrailerVectorEnv(8, max_episode_steps=3)
    _, infos = vec.reset(seed=0, options={"start": box})
    assert np.all((infos["x"] >= 1) & (infos["x"] <= 2))
    for _t in range(4):
        _, _, _, _, infos = vec.step(np.zeros((8, 1)))
    assert np.all(infos["steps"] == 0)  # reset by autoreset at step 4
    assert np.all(infos["y"] >= 100)
    # "state" and "start" exclude each other, everywhere.
    for e in (env, vec):
        with pytest.raises(ValueError, match=r"'state' and 'start' exclude each other"):
            e.reset(options={"state": (0, 100, 0, 0), "start": "hard"})
    with pytest.raises(ValueError, match=r"unknown options.start 'easy'"):
        env.reset(options={"start": "easy"})
    with pytest.raises(ValueError, match=r"invalid start x = -150"):
        vec.reset(options={"start": {"x": (-150.0, 0.0)}})


def test_reset_option_start_in_sb3_adapter():
    pytest.importorskip("stable_baselines3")
    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

    vec = TruckTrailerVecEnv(3)
    vec.set_options({"start": {"y": (10.0, 11.0)}})
    vec.reset()
    assert all(10 <= i["y"] <= 11 for i in vec.reset_infos)
    vec.reset()
    assert all(i["y"] >= 100 for i in vec.reset_infos)
    vec.set_options([{"start": "hard"}, {}, {}])
    with pytest.raises(ValueError, match=r"'start' must be given for every sub-env or for none"):
        vec.reset()


def test_start_keeps_the_seeded_sequence():
    """A start box changes where the draws land, not how many: the same seed gives the same
    uniforms, so two boxes of the same shape give affinely related starts."""
    a = _starts(TruckTrailerEnv(start={"x": (0.0, 1.0)}), 50)
    b = _starts(TruckTrailerEnv(start={"x": (10.0, 12.0)}), 50)
    np.testing.assert_allclose(b[:, 0], 10 + 2 * a[:, 0], atol=1e-12)
    np.testing.assert_array_equal(a[:, 1:], b[:, 1:])


# ------------------------------------------------------------------------------ randomize


def test_randomized_rig_is_in_info_within_ranges_and_used_by_the_dynamics():
    env = TruckTrailerEnv(randomize=RANDOMIZE, max_episode_steps=200)
    env.reset(seed=9)
    drawn = []
    for ep in range(15):
        obs, info = env.reset()
        start = tuple(info[k] for k in ("x", "y", "alpha", "beta"))
        p = {k: info[k] for k in ("v", "cab_length", "trailer_length")}
        for k, (lo, hi) in RANDOMIZE.items():
            assert lo <= p[k] <= hi
        drawn.append(p)
        fixed = TruckTrailerEnv(params=p, max_episode_steps=200)
        o2, _ = fixed.reset(options={"state": start})
        np.testing.assert_array_equal(obs, o2)
        for t in range(200):
            a = _actions(t + ep)[0]
            r1, r2 = env.step(a), fixed.step(a)
            np.testing.assert_array_equal(r1[0], r2[0])
            assert r1[1:4] == r2[1:4]
            assert {k: r1[4][k] for k in p} == p  # the rig stays in info all episode
            assert {k: r1[4][k] for k in r2[4]} == r2[4]
            if r1[2] or r1[3]:
                break
    assert len({tuple(d.values()) for d in drawn}) == len(drawn)
    # A rig drawn differently from the default changes the trajectory.
    assert any(d["trailer_length"] != 8.0 for d in drawn)


def test_randomize_one_parameter_and_starts_unchanged():
    env = TruckTrailerEnv(randomize={"trailer_length": (6.0, 10.0)})
    _, info = env.reset(seed=1)
    assert info["v"] == 1.0 and info["cab_length"] == 2.0
    assert 6 <= info["trailer_length"] <= 10
    # The rig has its own stream: the starts are those without randomize.
    np.testing.assert_array_equal(
        _starts(TruckTrailerEnv(randomize=RANDOMIZE), 100), _starts(TruckTrailerEnv(), 100)
    )
    # No randomize: no rig keys in info.
    assert "v" not in TruckTrailerEnv().reset(seed=0)[1]


def test_vector_infos_carry_each_sub_envs_rig():
    vec = TruckTrailerVectorEnv(
        5, randomize=RANDOMIZE, max_episode_steps=10, autoreset_mode=AutoresetMode.SAME_STEP
    )
    _, infos = vec.reset(seed=0)
    p0 = infos["trailer_length"].copy()
    assert len(set(p0.tolist())) == 5 and infos["_trailer_length"].all()
    for _t in range(10):
        _, _, term, trunc, infos = vec.step(np.zeros((5, 1)))
    assert (term | trunc).all()
    np.testing.assert_array_equal(infos["final_info"]["trailer_length"], p0)
    assert not np.any(infos["trailer_length"] == p0)


# ------------------------------------------------------------------------------ obs_noise


def test_obs_noise_keeps_info_and_starts_and_has_the_stated_sd():
    sig = np.array([2.0, 3.0, 4.0, 1.5])
    scale = np.array([100.0, 150.0, 180.0, 90.0])
    clean = TruckTrailerEnv(max_episode_steps=SHORT)
    noisy = TruckTrailerEnv(obs_noise=NOISE, max_episode_steps=SHORT)
    diffs = []
    for env in (clean, noisy):
        env.reset(seed=21)
    for ep in range(40):
        (oc, ic), (on, inn) = clean.reset(), noisy.reset()
        assert ic == inn  # the same start, noise-free in info
        diffs.append(on - oc)
        for t in range(SHORT):
            a = _actions(t + ep)[0]
            rc, rn = clean.step(a), noisy.step(a)
            assert rc[1:] == rn[1:]  # rewards, flags, info: the true state
            if np.all(np.abs(rc[0]) < 0.9):
                diffs.append(rn[0] - rc[0])
            if rc[2] or rc[3]:
                break
    d = np.array(diffs, dtype=np.float64)
    assert len(d) > 1000
    np.testing.assert_allclose(d.std(axis=0), sig / scale, rtol=0.08)
    assert np.all(np.abs(d.mean(axis=0)) < 0.2 * sig / scale)


def test_obs_noise_forms_and_zero_sigma():
    a = TruckTrailerEnv(obs_noise=1.5).config.obs_noise
    b = TruckTrailerEnv(obs_noise=[1.5] * 4).config.obs_noise
    c = TruckTrailerEnv(obs_noise=dict.fromkeys(("x", "y", "alpha", "beta"), 1.5)).config.obs_noise
    assert a == b == c == (1.5,) * 4
    # Zero sigma is no noise: the same observations as without.
    z, p = TruckTrailerEnv(obs_noise=0.0), TruckTrailerEnv()
    np.testing.assert_array_equal(z.reset(seed=1)[0], p.reset(seed=1)[0])
    # A component with sigma 0 stays exact while the others are noisy.
    e, c0 = TruckTrailerEnv(obs_noise={"alpha": 5.0}), TruckTrailerEnv()
    oe, oc = e.reset(seed=3)[0], c0.reset(seed=3)[0]
    assert oe[0] == oc[0] and oe[1] == oc[1] and oe[3] == oc[3] and oe[2] != oc[2]


def test_fused_policy_sees_the_noisy_observation():
    """The fused evaluator and a Python policy on the env see the same noisy observations:
    the records of every backend agree, and differ from the noise-free ones."""
    pol = resolve_policies(["fuzzy"])[0]
    cases = make_suite("hard").cases[:48]
    kw = dict(obs_noise={"x": 1.0, "alpha": 3.0}, steer_rate=5.0, params={"trailer_length": 6.0})
    recs = {b: run_episodes(pol, cases, backend=b, noise_seed=5, **kw)[0]
            for b in ("fused", "vector", "single")}  # fmt: skip
    assert recs["fused"] == recs["vector"] == recs["single"]
    plain = run_episodes(pol, cases, backend="fused", params={"trailer_length": 6.0})[0]
    assert plain != recs["fused"]
    other = run_episodes(pol, cases, backend="fused", noise_seed=6, **kw)[0]
    assert other != recs["fused"]


def test_runner_noise_is_per_case_whatever_the_batch():
    pol = resolve_policies(["fuzzy"])[0]
    cases = make_suite("hard").cases[:40]
    kw = dict(obs_noise=2.0, noise_seed=1)
    whole = run_episodes(pol, cases, **kw)[0]
    for lo, hi in ((0, 7), (7, 29), (29, 40)):
        part = run_episodes(pol, cases[lo:hi], case_offset=lo, **kw)[0]
        for a, b in zip(part, whole[lo:hi], strict=True):
            assert dict(a, case=a["case"] + lo) == b
    # A single case, with its index, through the per-step vector path.
    one = run_episodes(pol, cases[13:14], case_offset=13, backend="vector", **kw)[0][0]
    assert dict(one, case=13) == whole[13]


def test_evaluate_reports_the_perturbations():
    pol = resolve_policies(["fuzzy"])
    suite = make_suite("grid")
    rep = evaluate(pol, suite, obs_noise=1.0, steer_rate=4.0, params={"trailer_length": 10.0})
    cfg = rep["config"]
    assert cfg["obs_noise"] == [1.0] * 4 and cfg["steer_rate"] == 4.0 and cfg["noise_seed"] == 0
    assert cfg["params"] == {"v": 1.0, "cab_length": 2.0, "trailer_length": 10.0}
    plain = evaluate(pol, suite)
    assert not {"obs_noise", "steer_rate", "params", "noise_seed"} & set(plain["config"])
    with pytest.raises(ValueError, match=r"invalid steer_rate = 0"):
        evaluate(pol, suite, steer_rate=0)
    with pytest.raises(ValueError, match=r"invalid noise_seed = -1"):
        run_episodes(pol[0], suite.cases, noise_seed=-1)


# ------------------------------------------------------------------------------ steer_rate


@pytest.mark.parametrize("mode", ["steer", "setpoint", "residual"])
def test_steer_rate_limits_the_applied_angle(mode):
    rate = 2.5
    env = TruckTrailerEnv(action_mode=mode, steer_rate=rate, max_episode_steps=SHORT)
    free = TruckTrailerEnv(action_mode=mode, max_episode_steps=SHORT)
    env.reset(seed=0)
    free.reset(seed=0)
    core = env.unwrapped._core
    jumps = []
    for _ep in range(10):
        env.reset()
        free.reset()
        prev = 0.0
        assert core.last_theta == 0.0
        for t in range(SHORT):
            a = np.array([1.0 if (t // 5) % 2 else -1.0], dtype=np.float32)
            r = env.step(a)
            assert abs(core.last_theta - prev) <= rate + 1e-12
            prev = core.last_theta
            f = free.step(a)
            jumps.append(abs(free.unwrapped._core.last_theta))
            if r[2] or r[3] or f[2] or f[3]:
                break
    assert max(jumps) > rate  # unlimited, the same actions steer harder


# ------------------------------------------------------------------------------ stubs, docs


def test_docstrings_name_the_options():
    for doc in (TruckTrailerEnv.__doc__, TruckTrailerVectorEnv.__doc__):
        for word in ("start", "randomize", "obs_noise", "steer_rate"):
            assert word in doc, word
    pytest.importorskip("stable_baselines3")
    from truck_env.integrations import sb3_vecenv as sb3

    assert "steer_rate" in sb3.TruckTrailerVecEnv.__doc__


def test_restoring_a_corrupt_options_state_is_refused():
    env = TruckTrailerEnv(randomize=RANDOMIZE, obs_noise=1.0, steer_rate=2.0)
    env.reset(seed=0)
    snap = env._core.snapshot()
    extras = snap[-1]
    for bad in (
        (0.0, *extras[1:]),  # v = 0
        (3.0, *extras[1:]),  # v > cab_length
        (*extras[:3], float("nan"), *extras[4:]),  # the last steering angle
    ):
        with pytest.raises(ValueError, match=r"cannot restore state"):
            env._core.restore((*snap[:-1], bad))
    assert env._core.snapshot() == snap  # refused: nothing changed
    vec = TruckTrailerVectorEnv(2, obs_noise=1.0)
    vec.reset(seed=0)
    plain = TruckTrailerVectorEnv(2)
    plain.reset(seed=0)
    with pytest.raises(ValueError, match=r"with these options"):
        vec._c.batch.restore(plain._c.batch.snapshot())
