"""The natively batched Gymnasium vector env against single envs and Gymnasium's own."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import truck_env  # noqa: F401  (registers the env)
from truck_env import ENV_ID, _core
from truck_env.config import OUTCOMES
from truck_env.env import TruckTrailerEnv
from truck_env.vector import TruckTrailerVectorEnv, core_seed, core_seeds

MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


ACTION_MODES = ["steer", "hitch", "setpoint", "residual"]


def assert_same(a, b, where="") -> None:
    """Equal bit for bit, with the same types and dtypes (recursing into dicts and object
    arrays)."""
    if isinstance(a, dict):
        assert isinstance(b, dict), where
        assert sorted(a) == sorted(b), f"{where}: {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
        return
    if isinstance(a, tuple | list):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
        return
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert a.dtype == b.dtype, f"{where}: {a.dtype} != {b.dtype}"
        assert a.shape == b.shape, f"{where}: {a.shape} != {b.shape}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                assert_same(x, y, f"{where}[{i}]")
        else:
            assert np.array_equal(a, b), f"{where}: {a} != {b}"
        return
    assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


def random_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-1.2, 1.2, size=(n, 1)).astype(np.float32)


@pytest.mark.parametrize("autoreset", MODES)
@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_matches_sync_vector_env_bit_for_bit(autoreset, action_mode):
    n, seed = 5, 123
    kw = dict(action_mode=action_mode, max_episode_steps=40)
    vec = TruckTrailerVectorEnv(n, autoreset_mode=autoreset, **kw)
    ref = SyncVectorEnv([lambda: TruckTrailerEnv(**kw)] * n, autoreset_mode=autoreset)
    assert_same(vec.reset(seed=seed), ref.reset(seed=seed), "reset")
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(300):
        a = random_actions(rng, n)
        out, want = vec.step(a), ref.step(a)
        assert_same(out, want, f"step {t}")
        ends += int(np.sum(out[2] | out[3]))
    assert ends > 2 * n  # several autoresets per sub-env, including truncations
    # A reset without a seed continues every sub-env's RNG, as single envs do.
    assert_same(vec.reset(), ref.reset(), "second reset")


@pytest.mark.parametrize("autoreset", MODES)
def test_env_i_equals_single_env_seeded_s_plus_i(autoreset):
    n, s = 4, 2024
    vec = TruckTrailerVectorEnv(n, autoreset_mode=autoreset, max_episode_steps=30)
    singles = [TruckTrailerEnv(max_episode_steps=30) for _ in range(n)]
    obs, _ = vec.reset(seed=s)
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=s + i)
        assert np.array_equal(obs[i], o)
    pending = [False] * n
    rng = np.random.default_rng(1)
    for _ in range(200):
        a = random_actions(rng, n)
        obs, rew, term, trunc, info = vec.step(a)
        for i, e in enumerate(singles):
            if pending[i]:  # NEXT_STEP: this step resets it
                o, _ = e.reset()
                pending[i] = False
                assert np.array_equal(obs[i], o)
                assert rew[i] == 0.0 and not term[i] and not trunc[i]
                continue
            o, r, te, tr, inf = e.step(a[i])
            assert rew[i] == r and term[i] == te and trunc[i] == tr
            if te or tr:
                if autoreset == AutoresetMode.SAME_STEP:
                    assert np.array_equal(info["final_obs"][i], o)
                    assert info["final_info"]["outcome"][i] == inf["outcome"]
                    assert info["final_info"]["is_success"][i] == inf["is_success"]
                    o, _ = e.reset()
                else:
                    pending[i] = True
                    assert info["is_success"][i] == inf["is_success"]
            assert np.array_equal(obs[i], o)


def test_documented_core_seed():
    env = TruckTrailerEnv()
    env.reset(seed=77)
    core = _core.Episode(env.config, "steer")
    core.seed(core_seed(77))
    env2 = TruckTrailerEnv()
    obs, _ = env2.reset(seed=77)
    assert np.array_equal(core.reset(None), obs)


def test_core_seeds_match_gymnasium_seeding():
    # The Rust derivation (numpy's SeedSequence + PCG64) against the installed numpy, over
    # small, word-boundary, 64-bit and random seeds; beyond 64 bits it falls back to numpy.
    rng = np.random.default_rng(3)
    seeds = list(range(300)) + [2**31, 2**32 - 1, 2**32, 2**32 + 1, 2**63 - 1, 2**63, 2**64 - 1]
    seeds += [int(s) for s in rng.integers(0, 2**63, 300)] + [
        int(s) << 1 for s in rng.integers(0, 2**63, 50)
    ]
    seeds += [2**64, 2**100 + 7]
    want = [int(seeding.np_random(s)[0].integers(0, 2**63)) for s in seeds]
    assert core_seeds(seeds) == want
    assert [core_seed(s) for s in seeds[:20]] == want[:20]
    assert core_seeds(np.arange(5, dtype=np.int64)) == want[:5]
    with pytest.raises(gym.error.Error, match="greater or equal to zero"):
        core_seeds([-1])  # as gymnasium's own seeding


def test_spaces_shapes_dtypes_and_metadata():
    n = 7
    vec = TruckTrailerVectorEnv(n)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert TruckTrailerVectorEnv(2, autoreset_mode="SameStep").metadata["autoreset_mode"] == (
        AutoresetMode.SAME_STEP
    )
    assert vec.single_observation_space == TruckTrailerEnv().observation_space
    assert vec.single_action_space == TruckTrailerEnv().action_space
    assert vec.observation_space.shape == (n, 4) and vec.action_space.shape == (n, 1)
    obs, info = vec.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (n, 4)
    assert vec.observation_space.contains(obs)
    for _ in range(50):
        obs, rew, term, trunc, info = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(obs)
        assert rew.dtype == np.float64 and rew.shape == (n,)
        assert term.dtype == np.bool_ and trunc.dtype == np.bool_
        assert info["outcome"].dtype == object
        for k in ("x", "y", "alpha", "beta", "steps", "outcome"):
            assert info[f"_{k}"].all()
    # (N,) actions, float64 actions and lists are accepted too.
    vec.step(np.zeros(n))
    vec.step([0.0] * n)
    # The returned arrays are fresh each step.
    o1 = vec.step(np.zeros((n, 1), np.float32))[0]
    o1c = o1.copy()
    vec.step(np.zeros((n, 1), np.float32))
    assert np.array_equal(o1, o1c)


def test_next_step_semantics():
    vec = TruckTrailerVectorEnv(2, max_episode_steps=3)
    vec.reset(seed=1)
    for _ in range(2):
        _, _, term, trunc, info = vec.step(np.zeros((2, 1)))
        assert not trunc.any() and not info["is_success"].any()  # the key is in every step
    _, rew, term, trunc, info = vec.step(np.zeros((2, 1)))
    assert trunc.all() and not term.any()
    assert list(info["outcome"]) == ["truncated"] * 2
    assert info["_is_success"].all() and not info["is_success"].any()
    assert (info["steps"] == 3).all()
    obs, rew, term, trunc, info = vec.step(np.full((2, 1), np.nan))  # ignored: resetting
    assert (rew == 0).all() and not (term | trunc).any()
    assert (info["steps"] == 0).all() and list(info["outcome"]) == ["running"] * 2


def test_same_step_semantics_and_docking():
    vec = TruckTrailerVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP)
    vec.reset(seed=3, options={"state": [[0.0, 10.5, 0.0, 0.0], [50.0, 150.0, 0.0, 0.0]]})
    for _ in range(10):
        _, _, term, trunc, info = vec.step(np.zeros((2, 1)))
        assert "final_obs" not in info
    obs, rew, term, trunc, info = vec.step(np.zeros((2, 1)))
    assert list(term) == [True, False]
    assert list(info["_final_obs"]) == [True, False] and info["final_obs"][1] is None
    fi = info["final_info"]
    assert fi["outcome"][0] == "docked" and fi["is_success"][0] and fi["steps"][0] == 11
    assert fi["y"][0] == 0.0
    assert info["steps"][0] == 0 and info["outcome"][0] == "running"
    assert info["final_obs"][0][1] == -1.0  # y = 0 at the dock line
    assert obs[0][1] > -1.0  # already the next episode's first observation


def test_reset_options_and_errors():
    vec = TruckTrailerVectorEnv(3)
    obs, info = vec.reset(options={"state": (10.0, 100.0, 5.0, -5.0)})
    assert np.allclose(info["x"], 10.0) and np.allclose(info["beta"], -5.0)
    with pytest.raises(ValueError, match="x = 150"):
        vec.reset(options={"state": [[0, 100, 0, 0], [150, 100, 0, 0], [0, 100, 0, 0]]})
    with pytest.raises(ValueError, match="shape"):
        vec.reset(options={"state": [[0, 100, 0, 0]] * 2})
    with pytest.raises(ValueError, match="unknown reset options"):
        vec.reset(options={"stat": None})
    vec.reset(seed=0)
    before = vec.states()
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.array([[0.0], [np.nan], [0.0]]))
    assert np.array_equal(vec.states(), before)  # nothing moved
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros(4))
    with pytest.raises(RuntimeError, match="reset"):
        TruckTrailerVectorEnv(2).step(np.zeros(2))
    with pytest.raises(ValueError, match="num_envs"):
        TruckTrailerVectorEnv(0)
    with pytest.raises(ValueError, match="action_mode"):
        TruckTrailerVectorEnv(2, action_mode="drive")
    with pytest.raises(ValueError, match="autoreset_mode"):
        TruckTrailerVectorEnv(2, autoreset_mode="Disabled")
    with pytest.raises(ValueError, match="tol_x"):
        TruckTrailerVectorEnv(2, tol_x=-1.0)


def test_core_batch_errors_are_value_errors():
    b = _core.Batch(_core.TaskConfig(), 2)
    obs = np.zeros((2, 4), np.float32)
    b.reset(obs)
    bufs = (np.zeros(2), np.zeros(2, bool), np.zeros(2, bool), np.zeros(2, np.uint8))
    with pytest.raises(ValueError):
        b.step(np.zeros(3), obs, *bufs)
    with pytest.raises(ValueError):
        b.step(np.zeros(2), np.zeros((3, 4), np.float32), *bufs)
    with pytest.raises(ValueError):
        b.step(np.zeros(2, np.int64), obs, *bufs)
    with pytest.raises(ValueError):
        b.seed([1, 2, 3])


def test_setpoint_vector_env_takes_a_user_inner_loop():
    from truck_env.fuzzy import FuzzyController

    with pytest.raises(ValueError, match="FLC_C"):
        TruckTrailerVectorEnv(2, action_mode="setpoint", flc_c=FuzzyController.default("flc_t"))


@pytest.mark.parametrize("autoreset", MODES)
@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_threaded_equals_unthreaded(autoreset, action_mode):
    n = 4096
    a = TruckTrailerVectorEnv(n, action_mode=action_mode, autoreset_mode=autoreset,
                              max_episode_steps=50)  # fmt: skip
    b = TruckTrailerVectorEnv(n, action_mode=action_mode, autoreset_mode=autoreset,
                              max_episode_steps=50)  # fmt: skip
    a.parallel_threshold = 2**62
    b.parallel_threshold = 1
    b.autotune = False  # always threaded
    assert_same(a.reset(seed=9), b.reset(seed=9))
    rng = np.random.default_rng(2)
    for t in range(120):
        act = random_actions(rng, n)
        assert_same(a.step(act), b.step(act), f"step {t}")


@pytest.mark.parametrize("env_id", ["truck_env/TruckTrailer-v0", "truck_env/VecTest-v0"])
def test_make_vec_entry_point(env_id):
    if env_id == "truck_env/VecTest-v0" and env_id not in gym.registry:
        # The registration truck_env/__init__.py makes, on a private id.
        gym.register(
            id=env_id,
            entry_point="truck_env.env:TruckTrailerEnv",
            vector_entry_point="truck_env.vector:TruckTrailerVectorEnv",
        )
    if gym.spec(env_id).vector_entry_point is None:
        pytest.skip("vector_entry_point not registered yet")
    for mode in (None, "vector_entry_point"):
        envs = gym.make_vec(
            env_id, num_envs=3, vectorization_mode=mode, max_episode_steps=20,
            action_mode="hitch", autoreset_mode=AutoresetMode.SAME_STEP,
        )  # fmt: skip
        assert isinstance(envs.unwrapped, TruckTrailerVectorEnv)
        assert envs.num_envs == 3 and envs.max_episode_steps == 20
        assert envs.action_mode == "hitch"
        assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        envs.reset(seed=0)
        envs.step(envs.action_space.sample())
        envs.close()
    # And the sync mode still builds SyncVectorEnv over single envs.
    sync = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync")
    assert isinstance(sync, SyncVectorEnv)


def test_entry_point_accepts_make_vec_kwargs():
    envs = gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=10, tolerance="strict")
    assert envs.num_envs == 2 and envs.config.tol_x == 0.5


def test_render_env_0():
    vec = TruckTrailerVectorEnv(2, render_mode="rgb_array")
    vec.reset(seed=0)
    for _ in range(5):
        vec.step(np.zeros((2, 1)))
    frames = vec.render()  # one frame per sub-env (Gymnasium's VectorEnv.render)
    assert isinstance(frames, tuple) and len(frames) == 2
    frame = frames[0]
    single = TruckTrailerEnv(render_mode="rgb_array")
    single.reset(seed=0)
    for _ in range(5):
        single.step(np.zeros(1))
    assert frame.dtype == np.uint8 and frame.ndim == 3
    assert np.array_equal(frame, single.render())
    with pytest.raises(ValueError):
        TruckTrailerVectorEnv(2, render_mode="human")


def test_pickle_roundtrip_continues_identically():
    vec = TruckTrailerVectorEnv(3, autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=25)
    vec.reset(seed=4)
    rng = np.random.default_rng(5)
    for _ in range(30):
        vec.step(random_actions(rng, 3))
    clone = pickle.loads(pickle.dumps(vec))
    for t in range(60):
        a = random_actions(rng, 3)
        assert_same(vec.step(a), clone.step(a), f"step {t}")


def test_same_step_final_infos_are_fresh_and_none_elsewhere():
    """The ended sub-envs' final_obs rows and final_info arrays are new objects each step: a
    reference kept from one step is not changed by the next ones."""
    from gymnasium.vector import AutoresetMode

    n = 64
    env = TruckTrailerVectorEnv(n, autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=5)
    env.reset(seed=3)
    kept = []
    for t in range(12):
        _, _, term, trunc, info = env.step(np.full((n, 1), 0.3 * ((-1) ** t)))
        done = term | trunc
        if not done.any():
            continue
        fo = info["final_obs"]
        assert fo.dtype == object and fo.shape == (n,)
        assert all(fo[i] is None for i in np.flatnonzero(~done))
        assert info["final_info"]["outcome"][~done].tolist() == [None] * int((~done).sum())
        rows = [fo[i] for i in np.flatnonzero(done)]
        assert all(r.shape == (4,) and r.dtype == np.float32 for r in rows)
        kept.append(([r.copy() for r in rows], rows, info["final_info"]["x"].copy(),
                     info["final_info"]["x"]))  # fmt: skip
    assert len(kept) >= 2
    for copies, rows, x_copy, x in kept:
        for c, r in zip(copies, rows, strict=True):
            assert c.tobytes() == r.tobytes()
        assert x_copy.tobytes() == x.tobytes()


@pytest.mark.parametrize("autoreset", MODES)
def test_step_infos_are_fresh_and_kept_references_do_not_change(autoreset):
    """Every array a step returns (its infos' included) is a new object that later steps leave
    alone; the outcome names where episodes ended agree with the flags and is_success."""
    n = 300
    env = TruckTrailerVectorEnv(n, autoreset_mode=autoreset, max_episode_steps=7)
    env.reset(seed=5)
    rng = np.random.default_rng(2)
    kept, ends, seen = [], 0, set()
    for _ in range(40):
        out = env.step(random_actions(rng, n))
        _, _, term, trunc, info = out
        done = term | trunc
        ends += int(done.sum())
        same = autoreset == AutoresetMode.SAME_STEP
        names = info["final_info"]["outcome"] if same and done.any() else None
        if not same:
            names = info["outcome"]
            assert names.dtype == object and names.shape == (n,) and names.flags.writeable
            assert all(names[i] == "running" for i in np.flatnonzero(~done))
        elif names is not None:
            assert all(names[i] is None for i in np.flatnonzero(~done))
            assert list(info["outcome"]) == ["running"] * n  # already the new episodes
        if done.any():
            ok = info["is_success"] if autoreset == AutoresetMode.NEXT_STEP else None
            ok = info["final_info"]["is_success"] if ok is None else ok
            assert np.array_equal(ok, np.array([x == "docked" for x in names]))
            for i in np.flatnonzero(done):
                assert names[i] in OUTCOMES and names[i] != "running"
                assert (names[i] == "truncated") == (trunc[i] and not term[i])
                seen.add(names[i])
        else:
            assert not info["is_success"].any() and "final_info" not in info
        kept.append((out, pickle.dumps(out)))
    assert ends > n and "truncated" in seen and len(seen) >= 2
    for out, blob in kept:
        assert_same(out, pickle.loads(blob))
    ids = [id(o[4]["outcome"]) for o, _ in kept]
    if autoreset == AutoresetMode.NEXT_STEP:
        assert len(set(ids)) == len(ids)


def test_batch_outcome_infos():
    b = TruckTrailerVectorEnv(1)._c.batch
    codes = np.array([0, 1, 2, 3, 4, 5, 0, 1], dtype=np.uint8)
    names, ok, ended = b.outcome_infos(codes)
    assert names.dtype == object and names.tolist() == [OUTCOMES[c] for c in codes]
    assert ok.tolist() == (codes == 1).tolist() and ended.tolist() == (codes != 0).tolist()
    names, ok, ended = b.outcome_infos(codes, ended_only=True)
    assert names.tolist() == [None if c == 0 else OUTCOMES[c] for c in codes]
    names, ok, ended = b.outcome_infos(np.zeros(3, np.uint8))
    assert names.tolist() == ["running"] * 3 and ok is None and ended is None
    names, ok, ended = b.outcome_infos(np.zeros(0, np.uint8))
    assert names.shape == (0,) and ok is None
    with pytest.raises(ValueError, match="unknown outcome code 6"):
        b.outcome_infos(np.array([0, 6], np.uint8))
    with pytest.raises(TypeError):
        b.outcome_infos(np.zeros(3, np.int64))


def test_outcome_names_are_reused_only_when_no_one_holds_them():
    """``outcome_infos`` refills one of its last two name arrays in place when every other
    reference to it is gone: what a caller holds never changes, and what it wrote into, or
    reshaped or froze, before letting go never shows up in a later step."""
    import sys

    b = TruckTrailerVectorEnv(1)._c.batch
    rng = np.random.default_rng(3)
    steps = [rng.integers(0, 6, size=300).astype(np.uint8) for _ in range(40)]
    want = [[OUTCOMES[c] for c in codes] for codes in steps]
    held = []
    for t, codes in enumerate(steps):
        names = b.outcome_infos(codes)[0]
        assert names.tolist() == want[t] and names.flags.writeable and names.shape == (300,)
        if t % 5 == 0:
            held.append((t, names))  # kept: must stay as it was
        elif t % 5 == 1:
            names[:7] = "garbage"  # written into, then released
            names[7] = held  # a foreign object, released with the array
        elif t % 5 == 2:
            names.shape = (3, 100)  # reshaped in place, then released
        elif t % 5 == 3:
            names.flags.writeable = False  # frozen, then released
        del names
    for t, names in held:
        assert names.tolist() == want[t]
    # Reuse does happen when the caller lets go (the array id comes back), and references are
    # not leaked: the name objects' counts do not grow with the steps.
    codes = steps[0]
    ids = set()
    first = b.outcome_infos(codes)[0]
    obj = first[0]
    del first
    before = sys.getrefcount(obj)
    for _ in range(50):
        names = b.outcome_infos(codes)[0]
        ids.add(id(names))
        del names
    assert sys.getrefcount(obj) == before
    assert len(ids) <= 2
    assert sys.getrefcount(held) == 2  # the foreign object was released by the refill


@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_every_kernel_build_gives_the_same_bits(action_mode):
    """``Batch.kernel``: each build this CPU runs (the baseline always; AVX2 and AVX-512 where
    the CPU has them) steps to the same bits as the default (``BATCH_KERNEL``), ends and
    resets included; a build the CPU lacks or an unknown name is a ValueError."""
    n, steps = 200, 150
    acts = np.random.default_rng(4).uniform(-1.2, 1.2, (steps, n, 1)).astype(np.float32)
    runs = {}
    for isa in ("baseline", "avx2", "avx512"):
        env = TruckTrailerVectorEnv(
            n, action_mode=action_mode, autoreset_mode=AutoresetMode.SAME_STEP
        )
        try:
            env._c.batch.kernel = isa
        except ValueError as e:
            assert isa != "baseline" and "needs instructions this CPU does not have" in str(e)
            continue
        assert env._c.batch.kernel == isa
        out = [env.reset(seed=11)]
        out += [env.step(a) for a in acts]
        runs[isa] = out
    assert "baseline" in runs and _core.BATCH_KERNEL in runs
    ends = sum(int(np.sum(o[2] | o[3])) for o in runs["baseline"][1:])
    assert ends > 20, ends
    for isa, out in runs.items():
        assert_same(out, runs["baseline"], isa)
    with pytest.raises(ValueError, match="unknown kernel 'neon'|unknown kernel \"neon\""):
        TruckTrailerVectorEnv(2)._c.batch.kernel = "neon"
