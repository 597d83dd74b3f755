"""The info contract (``TruckTrailerEnv``'s ## Info): the same keys at reset and every step,
numpy-typed values, ``is_success`` False until a docking, ``outcome_code`` beside the
readable ``outcome``; the vector env's and the SB3 adapter's infos alike; and the call forms
of the fuzzy and planner policies that tools built on SB3 use."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from truck_env import ENV_ID, TruckTrailerEnv, TruckTrailerVectorEnv
from truck_env.config import OUTCOME_CODES, OUTCOMES
from truck_env.policies import CascadedFuzzyPolicy, FLCTPolicy, PlannerPolicy

KEYS = ["x", "y", "alpha", "beta", "steps", "outcome", "outcome_code", "is_success"]
RIG = ["v", "cab_length", "trailer_length"]
TYPES = {
    "x": np.float64, "y": np.float64, "alpha": np.float64, "beta": np.float64,
    "steps": np.int64, "outcome": str, "outcome_code": np.uint8, "is_success": np.ndarray,
    "v": np.float64, "cab_length": np.float64, "trailer_length": np.float64,
}  # fmt: skip
RANDOMIZE = {"v": (0.8, 1.0), "trailer_length": (6.0, 9.0)}

# Starts that end each way under a zero steering action (steer mode).
DOCKS = (0.0, 10.5, 0.0, 0.0)
MISSES = (20.0, 10.5, 0.0, 0.0)


def _check(info, keys):
    assert list(info) == keys
    for k, v in info.items():
        assert type(v) is TYPES[k], (k, type(v))
        assert k == "outcome" or np.asarray(v).dtype.kind in "fiub"
    assert info["is_success"].shape == () and info["is_success"].dtype == bool
    assert bool(info["is_success"]) == (info["outcome_code"] == OUTCOME_CODES["docked"])
    if "outcome" in info:
        assert OUTCOMES[info["outcome_code"]] == info["outcome"]


@pytest.mark.parametrize("randomize", [None, RANDOMIZE])
@pytest.mark.parametrize("start", [DOCKS, MISSES, None])
def test_single_env_has_the_same_keys_at_every_step(randomize, start):
    keys = KEYS + (RIG if randomize else [])
    env = TruckTrailerEnv(randomize=randomize, max_episode_steps=40)
    options = None if start is None else {"state": start}
    _, info = env.reset(seed=2, options=options)
    _check(info, keys)
    assert info["outcome"] == "running" and info["outcome_code"] == 0 and info["steps"] == 0
    assert bool(info["is_success"]) is False
    seen = []
    for _ in range(60):
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        _check(info, keys)
        seen.append(str(info["outcome"]))
        if term or trunc:
            break
    assert term or trunc
    assert all(o == "running" for o in seen[:-1])
    want = {DOCKS: "docked", MISSES: "missed", None: "truncated"}[start]
    assert seen[-1] == want and info["outcome_code"] == OUTCOME_CODES[want]
    assert bool(info["is_success"]) is (want == "docked")


def test_outcome_name_false_leaves_only_numbers():
    env = TruckTrailerEnv(outcome_name=False, max_episode_steps=3)
    infos = [env.reset(seed=0)[1]] + [env.step(np.zeros(1, np.float32))[4] for _ in range(3)]
    keys = [k for k in KEYS if k != "outcome"]
    for info in infos:
        _check(info, keys)
    assert infos[-1]["outcome_code"] == OUTCOME_CODES["truncated"]
    vec = TruckTrailerVectorEnv(2, outcome_name=False)
    assert "outcome" not in vec.reset(seed=0)[1] and "_outcome" not in vec.reset(seed=0)[1]
    with pytest.raises(TypeError, match="outcome_name must be True or False"):
        TruckTrailerEnv(outcome_name="no")


def test_vector_env_infos_are_sync_vector_envs_with_the_same_keys_every_step():
    """The native vector env's infos have the same keys as ``SyncVectorEnv`` builds from the
    single env's, in every step, with every mask all true, and equal values."""
    n, kw = 3, dict(max_episode_steps=12, randomize=RANDOMIZE)
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        vec = TruckTrailerVectorEnv(n, autoreset_mode=mode, **kw)
        ref = gym.make_vec(
            ENV_ID, n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw
        )
        # Every sub-env docks at step 11; then random starts, truncated at 12 steps.
        infos = [vec.reset(seed=5, options={"state": DOCKS})[1]]
        rinfos = [ref.reset(seed=5, options={"state": DOCKS})[1]]
        for _ in range(30):
            infos.append(vec.step(np.zeros((n, 1), np.float32))[4])
            rinfos.append(ref.step(np.zeros((n, 1), np.float32))[4])
        keys = set(KEYS + RIG)
        keys |= {"_" + k for k in keys}
        ended = 0
        for t, (info, rinfo) in enumerate(zip(infos, rinfos, strict=True)):
            top = set(info) - {"final_obs", "_final_obs", "final_info", "_final_info"}
            assert top == keys and set(info) == set(rinfo), (mode, t)
            for k in KEYS + RIG:
                assert info["_" + k].all(), (k, t)
                assert np.array_equal(info[k], rinfo[k]), (mode, t, k)
            assert info["outcome_code"].dtype == np.uint8 and info["is_success"].dtype == bool
            if "final_info" in info:
                fi, rfi = info["final_info"], rinfo["final_info"]
                assert set(fi) == set(rfi) == keys
                m = fi["_outcome"]
                ended += int(m.sum())
                for k in KEYS + RIG:
                    assert np.array_equal(fi[k][m], rfi[k][m]), (mode, t, k)
            if mode == AutoresetMode.SAME_STEP:
                assert not info["outcome_code"].any() and not info["is_success"].any()
        assert ended >= 3 or mode == AutoresetMode.NEXT_STEP
        # NEXT_STEP: the step that ended sub-env 0's episode says it docked.
        if mode == AutoresetMode.NEXT_STEP:
            docked = [t for t, i in enumerate(infos) if i["is_success"][0]]
            assert docked and infos[docked[0]]["outcome"][0] == "docked"
            assert infos[docked[0]]["outcome_code"][0] == OUTCOME_CODES["docked"]


def test_sb3_adapter_infos_have_the_single_envs_keys_and_types():
    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

    vec = TruckTrailerVecEnv(2, max_episode_steps=15, randomize=RANDOMIZE)
    vec.set_options({"state": DOCKS})
    vec.reset()
    keys = KEYS + RIG
    for info in vec.reset_infos:
        _check(info, keys)
    saw_dock = False
    for _ in range(20):
        _, _, dones, infos = vec.step(np.zeros((2, 1), np.float32))
        for i, info in enumerate(infos):
            extra = ["TimeLimit.truncated"] + (["terminal_observation"] if dones[i] else [])
            assert sorted(info) == sorted(keys + extra)
            _check({k: info[k] for k in keys}, keys)
            saw_dock |= bool(info["is_success"])
        for info in vec.reset_infos:
            _check(info, keys)
    assert saw_dock


@pytest.mark.parametrize(
    "policy", [CascadedFuzzyPolicy(), PlannerPolicy("steer", budget=200)], ids=["fuzzy", "planner"]
)
def test_policies_take_the_call_forms_of_sb3_tools(policy):
    obs = np.array([[0.2, 0.1, 0.05, 0.0], [-0.4, 0.3, -0.1, 0.05]], np.float32)
    want, _ = policy.predict(obs)
    assert np.array_equal(policy(obs), want)  # policy(obs) -> actions
    # imitation's rollout: get_actions(obs, states, episode_starts) -> (actions, states)
    acts, state = policy(obs, None, np.zeros(2, dtype=bool))
    assert np.array_equal(acts, want) and state is None
    acts, state = policy(obs, None)
    assert np.array_equal(acts, want) and state is None
    acts, state = policy(obs, episode_start=np.ones(2, dtype=bool))
    assert np.array_equal(acts, want) and state is None
    single = policy(obs[0])
    assert single.shape == (1,)


def test_flct_policy_call_forms():
    p = FLCTPolicy()
    obs = np.array([0.3, 0.2, 0.1, 0.0], np.float32)
    acts, state = p(obs, None, np.array([True]))
    assert np.array_equal(acts, p(obs)) and state is None
