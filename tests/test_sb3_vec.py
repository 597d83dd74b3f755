"""The Stable-Baselines3 VecEnv adapter against DummyVecEnv over single envs."""

from __future__ import annotations

import functools
import pickle

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor  # noqa: E402

from truck_env.env import TruckTrailerEnv  # noqa: E402
from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv  # noqa: E402


def assert_info_equal(a: dict, b: dict, where: str) -> None:
    assert sorted(a) == sorted(b), f"{where}: {sorted(a)} != {sorted(b)}"
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), f"{where}.{k}"
        else:
            assert type(a[k]) is type(b[k]) and a[k] == b[k], f"{where}.{k}: {a[k]} {b[k]}"


@pytest.mark.parametrize("action_mode", ["steer", "setpoint"])
def test_matches_dummy_vec_env_bit_for_bit(action_mode):
    n = 4
    kw = dict(action_mode=action_mode, max_episode_steps=35)
    vec = TruckTrailerVecEnv(n, **kw)
    ref = DummyVecEnv([lambda: TruckTrailerEnv(**kw)] * n)
    assert isinstance(vec, VecEnv)
    assert vec.seed(11) == ref.seed(11)
    o1, o2 = vec.reset(), ref.reset()
    assert o1.dtype == o2.dtype and np.array_equal(o1, o2)
    for i in range(n):
        assert_info_equal(vec.reset_infos[i], ref.reset_infos[i], f"reset_infos[{i}]")
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(250):
        a = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
        obs, rew, done, infos = vec.step(a)
        robs, rrew, rdone, rinfos = ref.step(a)
        assert obs.dtype == robs.dtype and np.array_equal(obs, robs), t
        assert rew.dtype == rrew.dtype and np.array_equal(rew, rrew), t
        assert done.dtype == rdone.dtype and np.array_equal(done, rdone), t
        for i in range(n):
            assert_info_equal(infos[i], rinfos[i], f"step {t} infos[{i}]")
            assert_info_equal(vec.reset_infos[i], ref.reset_infos[i], f"step {t} reset[{i}]")
        ends += int(done.sum())
    assert ends > n


def test_terminal_observation_and_time_limit_flag():
    vec = TruckTrailerVecEnv(2, max_episode_steps=4)
    vec.set_options({"state": (0.0, 100.0, 0.0, 0.0)})
    first = vec.reset()
    for _ in range(3):
        _, _, done, infos = vec.step(np.zeros((2, 1), np.float32))
        assert not done.any() and infos[0]["TimeLimit.truncated"] is False
    obs, rew, done, infos = vec.step(np.zeros((2, 1), np.float32))
    assert done.all()
    for i in range(2):
        assert infos[i]["TimeLimit.truncated"] is True
        assert bool(infos[i]["is_success"]) is False and infos[i]["outcome"] == "truncated"
        assert infos[i]["terminal_observation"].shape == (4,)
        assert infos[i]["terminal_observation"][1] < first[i][1]
        assert vec.reset_infos[i]["steps"] == 0
    # The new episodes are random draws (options apply to one reset only).
    assert not np.array_equal(obs, first)


def test_docked_is_success_and_terminated_is_not_time_limit():
    vec = TruckTrailerVecEnv(1)
    vec.set_options({"state": (0.0, 10.5, 0.0, 0.0)})
    vec.reset()
    for _ in range(11):
        _, _, done, infos = vec.step(np.zeros((1, 1), np.float32))
    assert done[0]
    assert bool(infos[0]["is_success"]) is True and infos[0]["TimeLimit.truncated"] is False


def test_attrs_methods_and_wrappers():
    vec = TruckTrailerVecEnv(3, action_mode="hitch")
    vec.reset()
    assert vec.get_attr("action_mode") == ["hitch"] * 3
    assert vec.get_attr("max_episode_steps", indices=[1]) == [1000]
    assert vec.has_attr("config") and not vec.has_attr("no_such_thing")
    states = vec.env_method("state")
    assert len(states) == 3 and all(len(s) == 4 for s in states)
    assert vec.env_method("state", indices=2) == [states[2]]
    assert vec.get_attr("steps") == [0, 0, 0]
    vec.set_attr("custom", 5)
    assert vec.get_attr("custom") == [5] * 3
    assert vec.env_is_wrapped(object) == [False] * 3
    assert vec.render_mode is None


def test_vec_monitor_and_evaluate_policy():
    vec = VecMonitor(TruckTrailerVecEnv(4, max_episode_steps=50))
    vec.seed(0)

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.zeros((len(obs), 1), np.float32), None

    mean, std = evaluate_policy(Zero(), vec, n_eval_episodes=8)
    assert np.isfinite(mean) and np.isfinite(std)
    rewards, lengths = evaluate_policy(Zero(), vec, n_eval_episodes=8, return_episode_rewards=True)
    assert len(rewards) == 8 and all(0 < n <= 50 for n in lengths)


def test_ppo_learns_a_few_steps():
    vec = TruckTrailerVecEnv(8, max_episode_steps=100)
    model = PPO("MlpPolicy", vec, n_steps=256, batch_size=256, n_epochs=1, seed=0, device="cpu")
    model.learn(2048)
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (8, 1)


def test_constructor_pickles_for_subproc_make_functions():
    make = functools.partial(TruckTrailerVecEnv, num_envs=2, action_mode="steer")
    clone = pickle.loads(pickle.dumps(make))
    vec = clone()
    assert vec.num_envs == 2
    # And a live instance pickles, continuing identically.
    vec.seed(3)
    vec.reset()
    vec.step(np.zeros((2, 1), np.float32))
    copy = pickle.loads(pickle.dumps(vec))
    a = np.full((2, 1), 0.3, np.float32)
    r1, r2 = vec.step(a), copy.step(a)
    assert np.array_equal(r1[0], r2[0]) and np.array_equal(r1[1], r2[1])


def test_nan_action_is_a_value_error():
    vec = TruckTrailerVecEnv(2)
    vec.reset()
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.array([[0.0], [np.nan]], np.float32))


def test_single_env_passes_sb3_check_env():
    check_env(TruckTrailerEnv(), warn=True)


def test_step_infos_are_fresh_dicts_with_the_comprehensions_keys():
    """`_core.step_infos` (the adapter's per-step infos, built in Rust) gives what the Python
    comprehension it replaced gave: the same keys in the same order, the single env's numpy
    types, one fresh dict per sub-env (a caller may mutate one), and a clear error on a bad
    shape."""
    from truck_env import _core

    rng = np.random.default_rng(3)
    state, steps = rng.normal(size=(5, 4)) * 50, np.arange(5, dtype=np.int64) * 7
    got = _core.step_infos(state, steps, True)
    x, y, alpha, beta = state.T.tolist()
    want = [
        {"x": a, "y": b, "alpha": c, "beta": d, "steps": s, "outcome": "running",
         "outcome_code": 0, "is_success": np.array(False), "TimeLimit.truncated": False}
        for a, b, c, d, s in zip(x, y, alpha, beta, steps.tolist(), strict=True)
    ]  # fmt: skip
    assert got == want and [list(d) for d in got] == [list(d) for d in want]
    # The single env's info types (its ## Info), so the adapter matches a DummyVecEnv of it.
    assert all(type(d["x"]) is np.float64 and type(d["steps"]) is np.int64 for d in got)
    assert all(type(d["outcome_code"]) is np.uint8 for d in got)
    assert not any(d["is_success"].flags.writeable for d in got)  # a shared read-only False
    assert "TimeLimit.truncated" not in _core.step_infos(state, steps, False)[0]
    got[0]["outcome"] = "docked"
    assert got[1]["outcome"] == "running" and len({id(d) for d in got}) == 5
    assert _core.step_infos(state, steps, True)[0]["outcome"] == "running"
    with pytest.raises(ValueError, match=r"state must have shape \(5, 4\)"):
        _core.step_infos(state[:4], steps, True)
    vec = TruckTrailerVecEnv(3)
    vec.reset()
    _, _, _, infos = vec.step(np.zeros((3, 1), dtype=np.float32))
    infos[0]["x"] = None  # the adapter's dicts are the caller's
    _, _, _, again = vec.step(np.zeros((3, 1), dtype=np.float32))
    assert isinstance(again[0]["x"], float)
