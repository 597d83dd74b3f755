"""DAgger (training.distill): config checks, and a tiny run that saves a model PPO.load alone
loads, acts on plain observations, is the same for the same seed and is evaluated per
iteration."""

import numpy as np
import pytest

from truck_env.training.distill import dagger_hyperparams
from truck_env.training.sb3_train import train
from truck_env.training.schema import load_config

pytest.importorskip("stable_baselines3")

TINY = """
algo = "DAgger"
seed = 3
total_timesteps = {total}
[env]
num_envs = 8
action_mode = "{mode}"
start = "hard"
[hyperparams]
iterations = 2
bc_timesteps = 600
dagger_timesteps = 600
finetune_timesteps = {ft}
finetune_envs = 4
finetune = {{ n_steps = 32, batch_size = 64, n_epochs = 2 }}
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
every = 128
"""


def _config(tmp_path, mode="steer", name="tiny", ft=0):
    p = tmp_path / f"{name}.toml"
    p.write_text(TINY.format(mode=mode, ft=ft, total=1200 + ft))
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


def test_coached_dagger_runs_and_repeats(tmp_path):
    cfg = _config(tmp_path)
    cfg["hyperparams"]["coach"] = True
    a = train(cfg, out=tmp_path / "a")
    b = train(cfg, out=tmp_path / "b")
    assert a["evaluations"][1]["samples"] > 600
    assert [e["loss"] for e in a["evaluations"]] == [e["loss"] for e in b["evaluations"]]


def test_finetune_follows_the_iterates_and_counts_its_steps(tmp_path):
    from stable_baselines3 import PPO

    cfg = _config(tmp_path, ft=200)  # PPO takes whole rollouts: 256 steps
    s = train(cfg, out=tmp_path / "ft")
    ev = s["evaluations"]
    # two iterates, then the fine-tune's evaluations every 128 steps, counted from the start
    assert [e["iteration"] for e in ev] == [0, 1, "ppo", "ppo"]
    assert [e["timesteps"] for e in ev] == [600, 1200, 1328, 1456] and s["total_timesteps"] == 1456
    assert (tmp_path / "ft" / "evaluations.csv").read_text().count("\n") == 5
    model = PPO.load(s["model"], device="cpu")
    assert model.num_timesteps == 256  # whole rollouts of 4 envs x 32 steps
    a, _ = model.predict(np.zeros((3, 4), np.float32), deterministic=True)
    assert a.shape == (3, 1)


def test_budget_is_checked_and_scaled(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text(TINY.format(mode="steer", ft=0, total=1300))
    with pytest.raises(ValueError, match="total_timesteps = 1300 but .* = 1200"):
        load_config(p)
    s = train(_config(tmp_path), total_timesteps=600, out=tmp_path / "half")
    # 300 + 300 steps: 38 steps of the 8 envs each (300 / 8 rounded to even)
    assert [e["timesteps"] for e in s["evaluations"]] == [304, 608]


def test_dagger_loads_as_ppo_in_the_evaluator(tmp_path):
    from truck_env.benchmark import load_sb3

    cfg = _config(tmp_path, mode="setpoint")
    s = train(cfg, total_timesteps=160, out=tmp_path / "run")
    pol = load_sb3(s["model"], "DAgger", "setpoint")
    assert pol.source["algo"] == "PPO" and pol.mode == "setpoint"


@pytest.mark.parametrize(
    ("hp", "match"),
    [
        ({"iterations": 0}, "iterations must be an integer >= 1"),
        ({"random_fraction": 1.5}, r"random_fraction must be a number in \[0, 1\]"),
        ({"dagger_timesteps": -1}, "dagger_timesteps must be an integer >= 0"),
        ({"finetune": 3}, "finetune must be a table"),
        ({"learning_rate": 0}, "learning_rate must be > 0"),
        ({"log_std": float("nan")}, "log_std must be a finite number"),
        ({"gamma": 0.99}, r"unknown DAgger \[hyperparams\] \['gamma'\]"),
        ({"policy_kwargs": [64]}, "policy_kwargs must be a table"),
        ({"coach": 1}, "coach must be true or false"),
        ({"coach": "yes"}, "coach must be true or false"),
        ({"coach_margin": 1.5}, r"coach_margin must be a number in \[0, 1\]"),
        ({"coach_margin": True}, r"coach_margin must be a number in \[0, 1\]"),
    ],
)
def test_bad_dagger_hyperparams_name_the_key(hp, match):
    with pytest.raises(ValueError, match=match):
        dagger_hyperparams(hp, "x.toml")


def test_dagger_config_refuses_a_mode_without_a_planner(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(TINY.format(mode="residual", ft=0, total=1200))
    with pytest.raises(ValueError, match="DAgger distils the planner"):
        load_config(p)
