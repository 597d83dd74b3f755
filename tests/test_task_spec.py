"""The task's arguments as one value (``truck_env.config.TaskSpec``): built and validated once,
handed down as it is to the envs, the SB3 adapter and the runners; the keyword arguments of
each build the same value."""

import dataclasses
import pickle

import gymnasium as gym
import numpy as np
import pytest

import truck_env
from truck_env import TaskSpec, TruckTrailerEnv, TruckTrailerVectorEnv, config
from truck_env.benchmark import evaluate, make_suite, resolve_policies, run_episodes

KW = dict(
    action_mode="setpoint",
    dynamics="kinematic",
    params={"trailer_length": 7.0},
    tolerance="strict",
    max_episode_steps=400,
    start="hard",
    obs_noise=[0.5, 0.0, 1.0, 0.0],
    steer_rate=6,
)


def _run(env, seed=3, steps=60):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.array([0.3], np.float32))
        out.append(obs)
    return np.array(out)


def test_keywords_and_the_value_make_the_same_env():
    task = TaskSpec.of(**KW)
    by_kw, by_task = TruckTrailerEnv(**KW), TruckTrailerEnv(task)
    assert by_kw.task == task and by_task.task is task
    assert np.array_equal(_run(by_kw), _run(by_task))
    assert task.options == {
        "start": "hard",
        "obs_noise": (0.5, 0.0, 1.0, 0.0),
        "steer_rate": 6.0,
    }
    assert task.config.trailer_length == 7.0 and task.config.tol_x == 0.5
    # The same value goes down unchanged: vector env, SB3 adapter, make.
    assert TruckTrailerVectorEnv(2, task).task is task
    assert truck_env.TruckTrailerVecEnv(2, task).task is task
    assert gym.make(truck_env.ENV_ID, task=task).unwrapped.task is task
    # Keywords given with a task replace its values (options merged).
    other = TaskSpec.of(task, dynamics="paper", steer_rate=None)
    assert other.dynamics == "paper" and "steer_rate" not in other.options
    assert other.options["start"] == "hard" and task.dynamics == "kinematic"


def test_each_value_is_parsed_once(monkeypatch):
    calls = []
    real = config.parse_obs_noise
    monkeypatch.setattr(config, "parse_obs_noise", lambda v: calls.append(v) or real(v))
    for make in (
        lambda: TruckTrailerEnv(obs_noise=1.0),
        lambda: TruckTrailerVectorEnv(3, obs_noise=1.0),
        lambda: truck_env.TruckTrailerVecEnv(3, obs_noise=1.0),
    ):
        calls.clear()
        make()
        assert calls == [1.0]
    task = TaskSpec.of(obs_noise=1.0)
    calls.clear()
    TruckTrailerEnv(task), TruckTrailerVectorEnv(2, task)
    assert calls == []  # a task is taken as it is


def test_the_runners_take_the_value():
    (fuzzy,) = resolve_policies(["fuzzy"])
    suite = make_suite("paper")
    task = TaskSpec.of(tolerance="strict", max_episode_steps=300, steer_rate=5.0)
    kw = dict(tolerance="strict", max_steps=300, steer_rate=5.0, progress=False)
    assert evaluate([fuzzy], suite, task, progress=False) == evaluate([fuzzy], suite, **kw)
    for backend in ("fused", "vector", "single"):
        a = run_episodes(fuzzy, suite.cases, task, backend=backend)[0]
        assert a == run_episodes(fuzzy, suite.cases, backend=backend, **kw)[0]


def test_an_option_the_core_takes_passes_through(monkeypatch):
    """Any ``_core.TaskConfig`` keyword listed in ``config.OPTIONS`` reaches the core as it is
    (here the rig's ``x_limit``, which is not an env option, made one for the test), so a new
    option needs no Python code."""
    monkeypatch.setattr(config, "OPTIONS", (*config.OPTIONS, "x_limit"))
    task = TaskSpec.of(x_limit=50.0, start={"x": (-40.0, 40.0)})
    assert task.options["x_limit"] == 50.0 and task.config.x_limit == 50.0
    env = TruckTrailerEnv(task)
    env.reset(seed=0, options={"state": (40.0, 150.0, -60.0, 0.0)})  # reversing towards +x
    term = False
    while not term:
        _, _, term, _, info = env.step(np.zeros(1, np.float32))
    assert info["outcome"] == "out_of_bounds" and 50.0 < info["x"] < 52.0
    with pytest.raises(TypeError, match="x_limit"):  # the core's own check, naming it
        TaskSpec.of(x_limit="wide")


def test_bad_task_arguments_name_the_field():
    with pytest.raises(TypeError, match=r"argument 'wind': not a task argument"):
        TaskSpec.of(wind=3.0)
    with pytest.raises(TypeError, match=r"argument 'wind': not a task argument"):
        TruckTrailerVectorEnv(2, wind=3.0)
    with pytest.raises(TypeError, match=r"argument 'reset_x': not a task argument"):
        TruckTrailerEnv(reset_x=(0.0, 1.0))  # the core's own keyword, set through start
    with pytest.raises(TypeError, match=r"task must be a TaskSpec"):
        TruckTrailerEnv("steer")
    with pytest.raises(ValueError, match=r"invalid obs_noise x = -1.0"):
        TaskSpec(options={"obs_noise": -1})


def test_the_value_is_frozen_and_pickles():
    task = TaskSpec.of(**KW, flc_c=None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.dynamics = "paper"
    again = pickle.loads(pickle.dumps(task))
    assert again == task and again.config.start == task.config.start
    env = pickle.loads(pickle.dumps(TruckTrailerEnv(task)))
    assert env.task == task


def test_an_unknown_keyword_reads_as_pythons_own_error():
    # TorchRL's GymEnv passes frameskip and retries without it on exactly this wording.
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'frameskip'"):
        gym.make("truck_env/TruckTrailer-v0", frameskip=1)
