"""DAgger (training.distill): config checks, and a tiny run that saves a model PPO.load alone
loads, acts on plain observations, is the same for the same seed and is evaluated per
iteration."""

import numpy as np
import pytest

from truck_env.training.config import load_config
from truck_env.training.distill import dagger_hyperparams
from truck_env.training.sb3 import train

pytest.importorskip("stable_baselines3")

TINY = """
algo = "DAgger"
seed = 3
total_timesteps = 1200
[env]
num_envs = 8
action_mode = "{mode}"
start = "hard"
[hyperparams]
iterations = 2
bc_share = 0.5
random_fraction = 0.25
label_frac = 0.05
fit_steps = 60
batch_size = 64
planner_budget = 200
policy_kwargs = {{ net_arch = [16, 16] }}
[eval]
suites = ["hard", "random:strict"]
episodes = 6
seed = 7
"""


def _config(tmp_path, mode="steer", name="tiny"):
    p = tmp_path / f"{name}.toml"
    p.write_text(TINY.format(mode=mode))
    return load_config(p)


def test_tiny_dagger_run_loads_with_ppo_and_repeats(tmp_path):
    from stable_baselines3 import PPO

    cfg = _config(tmp_path)
    s = train(cfg, out=tmp_path / "a")
    ev = s["evaluations"]
    # 600 behaviour-cloning steps (75 per env) then 600 DAgger steps, one evaluation each
    assert [e["timesteps"] for e in ev] == [600, 1200] and s["total_timesteps"] == 1200
    assert [e["actor"] for e in ev] == ["planner", "student"]
    assert ev[1]["samples"] > ev[0]["samples"] == 600  # every planner step is a pair
    assert {"success hard", "success random strict"} <= set(ev[0])
    assert (tmp_path / "a" / "best_model.zip").is_file()
    model = PPO.load(tmp_path / "a" / "model.zip", device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 4)).astype(np.float32)
    a, _ = model.predict(obs, deterministic=True)
    assert a.shape == (5, 1) and np.all(np.abs(a) <= 1)
    # the same seed, the same actions; another seed, another model
    b, _ = PPO.load(train(cfg, out=tmp_path / "b")["model"], device="cpu").predict(
        obs, deterministic=True
    )
    np.testing.assert_array_equal(a, b)
    c, _ = PPO.load(train(cfg, seed=4, out=tmp_path / "c")["model"], device="cpu").predict(
        obs, deterministic=True
    )
    assert not np.array_equal(a, c)


def test_dagger_loads_as_ppo_in_the_evaluator(tmp_path):
    from truck_env.evaluation import load_sb3

    cfg = _config(tmp_path, mode="setpoint")
    s = train(cfg, total_timesteps=160, out=tmp_path / "run")
    pol = load_sb3(s["model"], "DAgger", "setpoint")
    assert pol.source["algo"] == "PPO" and pol.mode == "setpoint"


@pytest.mark.parametrize(
    ("hp", "match"),
    [
        ({"iterations": 0}, "iterations must be an integer >= 1"),
        ({"bc_share": 1.5}, r"bc_share must be a number in \[0, 1\]"),
        ({"learning_rate": 0}, "learning_rate must be > 0"),
        ({"log_std": float("nan")}, "log_std must be a finite number"),
        ({"gamma": 0.99}, r"unknown DAgger \[hyperparams\] \['gamma'\]"),
        ({"policy_kwargs": [64]}, "policy_kwargs must be a table"),
    ],
)
def test_bad_dagger_hyperparams_name_the_key(hp, match):
    with pytest.raises(ValueError, match=match):
        dagger_hyperparams(hp, "x.toml")


def test_dagger_config_refuses_a_mode_without_a_planner(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(TINY.format(mode="residual"))
    with pytest.raises(ValueError, match="DAgger distils the planner"):
        load_config(p)
