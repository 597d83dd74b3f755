"""Gymnasium's and Stable-Baselines3's contracts where their generic suites found gaps: the
registered spec's step limit, one meaning of ``max_episode_steps`` in every vectorization mode,
vector rendering, scalar actions, DISABLED autoreset, and the SB3 adapter's per-index calls."""

import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import truck_env
from truck_env import ENV_ID, TruckTrailerEnv, TruckTrailerVectorEnv

MODES = ("vector_entry_point", "sync", "async")


def _run_to_end(env, seed=0, action=0.0):
    env.reset(seed=seed)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.array([action], np.float32))
        steps += 1
        if terminated or truncated:
            return steps, terminated, truncated, info


# --------------------------------------------------------------------------- the step limit


def test_registered_spec_tells_the_step_limit():
    assert gym.spec(ENV_ID).max_episode_steps == 1000
    env = gym.make(ENV_ID)
    assert env.spec.max_episode_steps == 1000
    assert env.unwrapped.max_episode_steps == 1000
    env = gym.make(ENV_ID, max_episode_steps=5)
    assert env.spec.max_episode_steps == 5
    steps, terminated, truncated, info = _run_to_end(env)
    assert (steps, terminated, truncated) == (5, False, True)
    assert info["outcome"] == "truncated" and bool(info["is_success"]) is False


@pytest.mark.parametrize("limit", [3, 1000, 2000])
def test_gym_make_limit_is_the_envs_own_truncation(limit):
    # Circling in place (full lock) never reaches the dock line, so the limit ends it.
    env = gym.make(ENV_ID, max_episode_steps=limit)
    env.reset(seed=0, options={"state": (0.0, 150.0, 0.0, 0.0)})
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        steps += 1
        if terminated or truncated:
            break
    if info["outcome"] == "truncated":
        assert steps == limit and truncated and not terminated
        assert bool(info["is_success"]) is False
    else:  # an episode that ends by itself ends the same way whatever the limit
        assert steps < limit and terminated
    # Without the wrapper the env's own limit is the same number.
    assert env.unwrapped.max_episode_steps == limit


def test_time_limit_by_hand_and_explicit_own_limit():
    env = gym.wrappers.TimeLimit(TruckTrailerEnv(), 4)
    steps, _, truncated, info = _run_to_end(env)
    assert (steps, truncated, info["outcome"]) == (4, True, "truncated")
    # An explicit limit of the env's own is never raised by a looser TimeLimit.
    env = gym.wrappers.TimeLimit(TruckTrailerEnv(max_episode_steps=3), 50)
    steps, _, truncated, info = _run_to_end(env)
    assert (steps, info["outcome"]) == (3, "truncated")
    # Nested limits: the tightest wins.
    env = gym.wrappers.TimeLimit(gym.make(ENV_ID, max_episode_steps=9), 6)
    steps, _, _, info = _run_to_end(env)
    assert (steps, info["outcome"]) == (6, "truncated")
    # No TimeLimit at all (make's max_episode_steps=-1): the default, and the spec says so.
    env = gym.make(ENV_ID, max_episode_steps=-1)
    assert env.spec.max_episode_steps == 1000


def test_wrappers_that_read_the_spec():
    env = gym.wrappers.TimeAwareObservation(gym.make(ENV_ID))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5,) and obs[-1] == 0
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(ENV_ID, max_episode_steps=7))
    assert env.spec.max_episode_steps == 7
    steps, _, _, info = _run_to_end(env)
    assert steps == 7 and info["episode"]["l"] == 7 and info["outcome"] == "truncated"


def test_vector_record_episode_statistics_and_spec_follow_the_limit():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    envs = RecordEpisodeStatistics(gym.make_vec(ENV_ID, num_envs=3, max_episode_steps=9))
    assert envs.unwrapped.spec.max_episode_steps == 9
    envs.reset(seed=0)
    for _ in range(8):
        assert not envs.step(np.zeros((3, 1), np.float32))[3].any()
    _, _, _, truncated, infos = envs.step(np.zeros((3, 1), np.float32))
    assert truncated.all()
    assert list(infos["episode"]["l"]) == [9, 9, 9] and list(infos["outcome"]) == ["truncated"] * 3


def test_pickled_stack_and_recreated_spec_continue_the_same():
    # Gymnasium's own test_pickling_env_stack / test_full_integration, on this env.
    def stack():
        env = gym.make(ENV_ID, max_episode_steps=12, render_mode="rgb_array")
        env = gym.wrappers.TimeAwareObservation(env)
        return gym.wrappers.NormalizeReward(env, gamma=0.8)

    # (TimeAwareObservation holds a lambda: cloudpickle, as AsyncVectorEnv sends envs.)
    for copy in (lambda e: cloudpickle.loads(cloudpickle.dumps(e)), lambda e: gym.make(e.spec)):
        env = stack()
        other = copy(env)
        a, b = env.reset(seed=123), other.reset(seed=123)
        assert data_equivalence(a, b)
        for _ in range(12):
            act = np.array([0.3], np.float32)
            a, b = env.step(act), other.step(act)
            assert data_equivalence(a, b)
        assert a[3] and a[4]["outcome"] == "truncated"
    # Mid-episode pickling keeps the limit the TimeLimit set.
    env = gym.make(ENV_ID, max_episode_steps=8)
    env.reset(seed=1)
    for _ in range(3):
        env.step(np.zeros(1, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(5):
        a, b = env.step(np.zeros(1, np.float32)), clone.step(np.zeros(1, np.float32))
        assert data_equivalence(a, b)
    assert b[3] and b[4]["outcome"] == "truncated"


def _rollout(mode, n=3, steps=40, seed=3, **kwargs):
    envs = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode=mode, **kwargs)
    out = [envs.reset(seed=seed)]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        out.append(envs.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32)))
    envs.close()
    return out


@pytest.mark.parametrize("autoreset", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("limit", [None, 7, 1500])
def test_make_vec_limit_means_one_thing_in_every_mode(limit, autoreset):
    kwargs = {} if limit is None else {"max_episode_steps": limit}
    mode = autoreset
    steps = 60 if limit != 1500 else 1600
    native = _rollout("vector_entry_point", steps=steps, autoreset_mode=mode, **kwargs)
    for m in ("sync", "async"):
        other = _rollout(m, steps=steps, vector_kwargs={"autoreset_mode": mode}, **kwargs)
        for k, (a, b) in enumerate(zip(native, other, strict=True)):
            assert data_equivalence(a, b), (m, k)
    truncations = [int(np.sum(step[3])) for step in native[1:]]
    if limit == 7:
        assert sum(truncations) > 0
        ended = [s for s in native[1:] if np.any(s[3])]
        info = ended[0][4] if mode == AutoresetMode.NEXT_STEP else ended[0][4]["final_info"]
        i = int(np.flatnonzero(ended[0][3])[0])
        assert info["outcome"][i] == "truncated" and not info["is_success"][i]


# --------------------------------------------------------------------------------- render


def test_vector_render_is_one_frame_per_env_as_the_single_env_draws_it():
    envs = gym.make_vec(ENV_ID, num_envs=3, render_mode="rgb_array")
    singles = [gym.make(ENV_ID, render_mode="rgb_array") for _ in range(3)]
    envs.reset(seed=5)
    for i, e in enumerate(singles):
        e.reset(seed=5 + i)
    rng = np.random.default_rng(1)
    for _ in range(25):
        a = rng.uniform(-1, 1, (3, 1)).astype(np.float32)
        envs.step(a)
        for i, e in enumerate(singles):
            e.step(a[i])
    frames = envs.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    for frame, e in zip(frames, singles, strict=True):
        np.testing.assert_array_equal(frame, e.render())


def test_record_video_and_human_rendering_vector_wrappers(tmp_path):
    # RecordVideo writes MP4s with moviepy; the vector HumanRendering tiles frames with cv2
    # (both in the dev extra).
    from gymnasium.wrappers.vector import HumanRendering, RecordVideo

    envs = RecordVideo(
        gym.make_vec(ENV_ID, num_envs=2, render_mode="rgb_array"),
        str(tmp_path),
        step_trigger=lambda t: t == 0,
        video_length=4,
    )
    envs.reset(seed=0)
    for _ in range(5):
        envs.step(np.zeros((2, 1), np.float32))
    envs.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0
    human = HumanRendering(gym.make_vec(ENV_ID, num_envs=2, render_mode="rgb_array"))
    human.reset(seed=0)
    human.step(np.zeros((2, 1), np.float32))
    human.close()


# ---------------------------------------------------------------------- actions, autoreset


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("action", [0, 0.5, np.float32(0.5), np.array(0.5)])
def test_vector_step_refuses_a_scalar_for_any_batch_size(n, action):
    envs = TruckTrailerVectorEnv(n)
    envs.reset(seed=0)
    before = envs.states().copy()
    with pytest.raises(TypeError, match=rf"actions must have shape \({n}, 1\) or \({n},\)"):
        envs.step(action)
    np.testing.assert_array_equal(envs.states(), before)
    envs.step(np.zeros(n))  # the (N,) form is still accepted


@pytest.mark.parametrize(
    "actions", [np.array([[True], [False]]), [None, None], [[0.1], [0.2, 0.3]]]
)
def test_vector_step_refuses_what_the_single_env_refuses(actions):
    # The single env takes numbers only (a bool action is a TypeError); so does the batch.
    envs = TruckTrailerVectorEnv(2)
    envs.reset(seed=0)
    with pytest.raises(TypeError, match=r"actions must be a float array"):
        envs.step(actions)
    with pytest.raises(TypeError):
        TruckTrailerEnv().step(np.array([True]))


def test_disabled_autoreset_is_refused_at_construction():
    for mode in (AutoresetMode.DISABLED, "disabled"):
        with pytest.raises(ValueError, match=r"DISABLED is not supported.*NEXT_STEP"):
            TruckTrailerVectorEnv(2, autoreset_mode=mode)
    with pytest.raises(ValueError, match=r"DISABLED is not supported"):
        gym.make_vec(ENV_ID, num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    # The route the message names works.
    envs = gym.make_vec(
        ENV_ID,
        num_envs=2,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED},
    )
    envs.reset(seed=0)
    envs.step(np.zeros((2, 1), np.float32))


# ------------------------------------------------------------------------- the SB3 adapter


@pytest.fixture
def vec():
    v = truck_env.TruckTrailerVecEnv(3)
    v.seed(0)
    v.reset()
    return v


def test_sb3_set_attr_honours_indices(vec):
    vec.set_attr("difficulty", 0.5)
    vec.set_attr("difficulty", 2.0, indices=1)
    vec.set_attr("tag", "x", indices=[0, 2])
    assert vec.get_attr("difficulty") == [0.5, 2.0, 0.5]
    assert vec.get_attr("tag", indices=[0, 2]) == ["x", "x"]
    with pytest.raises(AttributeError, match=r"no attribute 'tag'"):
        vec.get_attr("tag", indices=1)
    assert vec.env_method("get_wrapper_attr", "difficulty", indices=[1]) == [2.0]
    vec.env_method("set_wrapper_attr", "difficulty", 7.0, indices=2)
    assert vec.get_attr("difficulty") == [0.5, 2.0, 7.0]
    # The shared configuration is read per sub-env but cannot be set.
    assert vec.get_attr("action_mode", indices=[0, 1]) == ["steer", "steer"]
    for name in ("action_mode", "max_episode_steps", "config", "render_mode"):
        with pytest.raises(AttributeError, match=r"share one configuration"):
            vec.set_attr(name, None, indices=0)
    with pytest.raises(IndexError, match=r"sub-env index 3 out of range"):
        vec.get_attr("steps", indices=[3])


def test_sb3_env_method_acts_on_the_chosen_env_or_refuses(vec):
    before = vec.env_method("state")
    assert vec.env_method("state", indices=[2]) == [before[2]]
    assert vec.get_attr("steps", indices=0) == [0]
    for method in ("reset", "step", "close", "seed"):
        with pytest.raises(AttributeError, match=r"act on the whole VecEnv"):
            vec.env_method(method, indices=[0])
    assert vec.env_method("state") == before  # nothing was reset
    # Pickling keeps per-env attributes.
    vec.set_attr("difficulty", 3.0, indices=0)
    clone = pickle.loads(pickle.dumps(vec))
    assert clone.get_attr("difficulty", indices=0) == [3.0]


def test_sb3_get_images_follow_each_env():
    vec = truck_env.TruckTrailerVecEnv(2, render_mode="rgb_array")
    single = TruckTrailerEnv(render_mode="rgb_array")
    vec.seed(4)
    vec.reset()
    single.reset(seed=5)
    for _ in range(10):
        vec.step(np.full((2, 1), 0.4, np.float32))
        single.step(np.array([0.4], np.float32))
    images = vec.get_images()
    assert len(images) == 2
    np.testing.assert_array_equal(images[1], single.render())
