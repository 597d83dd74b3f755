"""Training: config checks and a smoke run that saves, reloads and acts the same."""

import json
import warnings

import numpy as np
import pytest

from truck_env.benchmark.resolve import load_sb3_model
from truck_env.training.sb3_train import train
from truck_env.training.schema import load_config

CONFIG = """
algo = "PPO"
seed = 3
total_timesteps = 4096
[env]
num_envs = 8
action_mode = "setpoint"
[hyperparams]
n_steps = 256
batch_size = 512
n_epochs = 2
policy_kwargs = { net_arch = [16, 16] }
[eval]
suite = "random"
episodes = 50
seed = 7
every = 2048
"""


def test_smoke_train_save_reload_act_the_same(tmp_path):
    from stable_baselines3 import PPO

    cfg_path = tmp_path / "smoke.toml"
    cfg_path.write_text(CONFIG)
    summary = train(load_config(cfg_path), out=tmp_path / "run")
    assert summary["total_timesteps"] >= 4096
    assert [e["timesteps"] for e in summary["evaluations"]][:2] == [2048, 4096]
    assert summary["fuzzy"] == 1.0  # the baseline docks all 50 seeded cases
    for e in summary["evaluations"]:
        assert 0.0 <= e["success_rate"] <= 1.0 and e["ci_low"] <= e["success_rate"] <= e["ci_high"]
    run = tmp_path / "run"
    for name in ("model.zip", "best_model.zip", "evaluations.csv", "train.json"):
        assert (run / name).is_file(), name
    assert list((run / "checkpoints").glob("*.zip"))
    # The saved model acts on plain observations with SB3 alone, as the live one did.
    loaded = PPO.load(run / "model.zip", device="cpu")
    again = PPO.load(run / "model.zip", device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 4)).astype(np.float32)
    a1, _ = loaded.predict(obs, deterministic=True)
    a2, _ = again.predict(obs, deterministic=True)
    assert a1.shape == (64, 1) and np.array_equal(a1, a2)


def test_same_seed_same_model(tmp_path):
    from stable_baselines3 import PPO

    cfg_path = tmp_path / "smoke.toml"
    cfg_path.write_text(CONFIG.replace("every = 2048", "every = 0"))
    cfg = load_config(cfg_path)
    train(cfg, out=tmp_path / "a", total_timesteps=2048)
    train(cfg, out=tmp_path / "b", total_timesteps=2048)
    obs = np.random.default_rng(1).uniform(-1, 1, (32, 4)).astype(np.float32)
    a = PPO.load(tmp_path / "a" / "model.zip").predict(obs, deterministic=True)[0]
    b = PPO.load(tmp_path / "b" / "model.zip").predict(obs, deterministic=True)[0]
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('algo = "DQN"\nseed = 0\ntotal_timesteps = 1', "algo"),
        ('algo = "PPO"\nseed = -1\ntotal_timesteps = 1', "seed"),
        ('algo = "PPO"\nseed = 0\ntotal_timesteps = 1\nlr = 3', "unknown keys"),
        ('algo = "PPO"\nseed = 0\ntotal_timesteps = 1\n[env]\nwheels = 4', r"\[env\]"),
        ('algo = "PPO"\nseed = 0\ntotal_timesteps = 1\n[eval]\nsuite = 3\nfoo = 1', r"\[eval\]"),
        ("algo = PPO", "smoke.toml"),
    ],
)
def test_bad_configs_name_the_key(tmp_path, text, match):
    p = tmp_path / "smoke.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_config(p)


def test_missing_config_and_cli_exit_code(tmp_path, capsys):
    from truck_env.cli import main

    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / "nope.toml")
    assert main(["train", str(tmp_path / "nope.toml")]) == 2
    assert "config not found" in capsys.readouterr().err


def test_shipped_configs_load():
    from pathlib import Path

    configs = sorted(Path(__file__).parents[1].glob("baselines/configs/*.toml"))
    assert len(configs) >= 11
    names = {c.stem for c in configs}
    for need in ("ppo", "sac", "td3"):
        assert {f"{need}_setpoint_paper", f"{need}_setpoint_kinematic"} <= names
    assert {"sac_steer_paper", "ppo_steer_paper", "ppo_residual_paper"} <= names
    for c in configs:
        cfg = load_config(c)
        assert cfg["env"]["action_mode"] in ("setpoint", "steer", "residual")
        assert cfg["env"]["dynamics"] in ("paper", "kinematic")


OFF_POLICY = """
algo = "{algo}"
seed = 1
total_timesteps = 600
[env]
num_envs = 4
action_mode = "setpoint"
[hyperparams]
learning_starts = 200
batch_size = 64
train_freq = 4
gradient_steps = 2
reward_scale = 0.5
{extra}
policy_kwargs = {{ net_arch = [16, 16] }}
[eval]
suites = ["hard", "random:strict"]
episodes = 20
seed = 7
every = 400
"""


@pytest.mark.parametrize(
    ("algo", "extra"),
    [("SAC", "use_sde = true"), ("TD3", 'noise_type = "normal"\nnoise_std = 0.2\nn_steps = 16')],
)
def test_off_policy_smoke_loads_with_sb3_alone(tmp_path, algo, extra):
    import stable_baselines3 as sb3

    cfg_path = tmp_path / "off.toml"
    cfg_path.write_text(OFF_POLICY.format(algo=algo, extra=extra))
    summary = train(load_config(cfg_path), out=tmp_path / "run")
    ev = summary["evaluations"]
    assert [e["timesteps"] for e in ev] == [400, 608]  # 600 rounded up to train_freq x 4 envs
    # one rate per eval suite; the first suite's also under the old keys
    assert set(ev[0]) >= {"success hard", "success random strict", "success_rate"}
    assert ev[0]["success_rate"] == ev[0]["success hard"]
    assert set(summary["fuzzy_all"]) == {"hard", "random strict"}
    # reward_scale and the noise keys are not constructor arguments; the saved model loads
    # with the algorithm's own load and acts on plain observations
    model = getattr(sb3, algo).load(tmp_path / "run" / "model.zip", device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (8, 4)).astype(np.float32)
    a, _ = model.predict(obs, deterministic=True)
    assert a.shape == (8, 1) and np.all(np.abs(a) <= 1)
    if algo == "TD3":
        # n-step returns are saved with the model; truck_env's loader does not pass on SB3's
        # warning that they are ignored (they are not: the saved buffer kwargs hold them)
        assert model.replay_buffer_kwargs["n_steps"] == 16
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            loaded, name = load_sb3_model(str(tmp_path / "run" / "model.zip"), "TD3")
        assert name == "TD3" and loaded.replay_buffer_kwargs["n_steps"] == 16
        assert not [w for w in caught if "n_steps" in str(w.message)]


def test_env_table_passes_through_to_the_env(tmp_path, monkeypatch):
    """[env] keys (start among them) reach TruckTrailerVecEnv's constructor unchanged."""
    import truck_env.integrations.sb3_vecenv as adapter
    from truck_env.training import sb3_train as training_sb3

    seen = {}
    real = adapter.TruckTrailerVecEnv

    def fake(**kwargs):
        seen.update(kwargs)
        kwargs.pop("start")
        return real(**kwargs)

    monkeypatch.setattr(adapter, "TruckTrailerVecEnv", fake)
    venv = training_sb3.make_vec_env({"num_envs": 2, "action_mode": "steer", "start": "hard"}, 0)
    venv.close()
    assert seen == {"num_envs": 2, "action_mode": "steer", "start": "hard"}
    p = tmp_path / "c.toml"
    p.write_text('algo = "TD3"\nseed = 0\ntotal_timesteps = 1\n[env]\nstart = "hard"\n')
    assert load_config(p)["env"]["start"] == "hard"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[eval]\nsuites = ["hard", "nope"]', "bad entry"),
        ('[eval]\nsuites = ["hard:loose"]', "bad entry"),
        ('[eval]\nsuites = "hard"', "list of strings"),
        ('[eval]\nsuite = "hard"\nsuites = ["hard"]', "not both"),
    ],
)
def test_bad_eval_suites(tmp_path, text, match):
    p = tmp_path / "c.toml"
    p.write_text('algo = "SAC"\nseed = 0\ntotal_timesteps = 1\n' + text)
    with pytest.raises(ValueError, match=match):
        load_config(p)


def _run_results():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "baselines" / "run_results.py"
    spec = importlib.util.spec_from_file_location("run_results", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_run_results_ceilings_and_resume(tmp_path):
    """The table's ceilings come from the shipped labels; a stored run counts as finished
    only with run.json and the config's current digest; validation seeds are disjoint."""
    import json

    rr = _run_results()
    hard = next(s for s in rr.SUITES if s[0] == "hard")
    assert rr.ceiling(hard, "paper", "setpoint")["rate"] == pytest.approx(1934 / 2000)
    assert rr.ceiling(hard, "paper", "residual")["rate"] == pytest.approx(1934 / 2000)
    assert rr.ceiling(hard, "paper", "steer")["rate"] == pytest.approx(1984 / 2000)
    reported = {s[3] for s in rr.SUITES} | {12345}
    assert not reported & {v[3] for v in rr.VALIDATION}
    cfg = load_config(_configs_dir() / "sac_setpoint_paper.toml")
    digest = rr._digests(cfg)
    assert len(digest) == 2  # SAC: also the digest of runs stored with SB3's use_sde write
    (tmp_path / "sac_setpoint_paper-s0").mkdir()
    assert rr._stored(tmp_path, "sac_setpoint_paper", 0, digest) is None
    (tmp_path / "sac_setpoint_paper-s0" / "run.json").write_text(
        json.dumps({"config_digest": rr.config_digest(cfg), "seed": 0})
    )
    assert rr._stored(tmp_path, "sac_setpoint_paper", 0, digest)["seed"] == 0
    assert rr._stored(tmp_path, "sac_setpoint_paper", 0, {"another"}) is None
    rows = [{"timesteps": 10, "success hard": 0.5, "success random strict": 0.7},
            {"timesteps": 20, "success hard": 0.7, "success random strict": 0.5},
            {"timesteps": 30, "success hard": 0.9, "success random strict": 0.4}]  # fmt: skip
    assert rr._best_step(rows) == 30


def test_run_results_targets_lines():
    """RESULTS.md's target lines: each of the baselines' targets with its figure and met / not
    met, computed from the runs, the shipped agents, their comparisons and the ceilings."""
    rr = _run_results()

    def run(config, algo, mode, dyn, seed, hard, strict=1.0, rnd=1.0, grid=1.0):
        m = {"hard": hard, "random strict": strict, "random": rnd, "grid": grid}
        return {"config": config, "algo": algo, "mode": mode, "dynamics": dyn, "seed": seed,
                "metrics": {k: {"success_rate": v} for k, v in m.items()}}  # fmt: skip

    runs = [run("ppo_sp", "PPO", "setpoint", "paper", s, h) for s, h in enumerate((0.94, 0.953))]
    runs += [run("sac_sp", "SAC", "setpoint", "paper", s, 0.5, rnd=r)
             for s, r in enumerate((0.99, 0.98))]  # fmt: skip
    runs += [run("ppo_k", "PPO", "setpoint", "kinematic", 0, 0.91, strict=0.97)]
    runs += [run("st", "DAgger", "steer", "paper", 0, 0.981, strict=0.989)]
    ceil = {("paper", "setpoint", "hard"): 0.967, ("kinematic", "setpoint", "hard"): 0.963,
            ("paper", "steer", "hard"): 0.992}  # fmt: skip
    ship = {
        "setpoint paper": {"config": "ppo_sp", "seed": 1, "mode": "setpoint", "dynamics": "paper"},
        "setpoint kinematic": {"config": "ppo_k", "seed": 0, "mode": "setpoint",
                               "dynamics": "kinematic"},
        "steer paper": {"config": "st", "seed": 0, "mode": "steer", "dynamics": "paper"},
    }  # fmt: skip
    cmp = {"residual paper": [
        {"suite": s, "baseline": "flc-t", "agent_rate": a, "baseline_rate": b,
         "success_diff": a - b, "significant": sig, "mcnemar": {"p": 0.001 if sig else 0.5}}
        for s, a, b, sig in (("random", 0.99, 1.0, True), ("hard", 0.9, 0.8, True))
    ]}  # fmt: skip
    text = "\n".join(rr._targets(runs, ship, cmp, ceil))
    assert "`sac_sp` mean `random` over 2 seeds >= 0.99: 0.985 (not met)" in text
    assert "`st` 0.981 against 0.992 (0.011 below): met" in text  # the smallest gap
    assert "shipped setpoint paper: `hard` 0.953 within 0.015 of the ceiling 0.967: met" in text
    assert (
        "shipped steer paper: `hard` 0.981 >= 0.98: met; `random` strict 0.989 >= 0.99: "
        "not met" in text
    )
    assert "within 0.02 of the paper agent: `hard` -0.043, `random strict` -0.030: not met" in text
    assert "below on random (not met); above it on `hard`: 0.900 against 0.800" in text


def test_run_results_from_scratch_ships_apart(tmp_path, monkeypatch):
    """``*_scratch`` configs stay out of the shipped agents' choice and ship as
    ``<algo>_<mode>_<dyn>_scratch.zip`` only when one of their runs is the best from-scratch
    run on validation; fine-tunes (``init``) and DAgger never count as from scratch."""
    rr = _run_results()
    (tmp_path / "models").mkdir()
    (tmp_path / "configs").symlink_to(_configs_dir())
    monkeypatch.setattr(rr, "HERE", tmp_path)

    def run(config, algo, dyn, seed, vh, hard=0.9, strict=1.0):
        m = {"val hard": vh, "val random strict": 1.0, "hard": hard, "random strict": strict}
        (tmp_path / "runs" / f"{config}-s{seed}").mkdir(parents=True, exist_ok=True)
        (tmp_path / "runs" / f"{config}-s{seed}" / "model.zip").write_text(f"{config} {seed}")
        metrics = {k: {"success_rate": v} for k, v in m.items()}
        return {"config": config, "algo": algo, "mode": "setpoint", "dynamics": dyn,
                "seed": seed, "metrics": metrics}  # fmt: skip

    runs = [run("td3_setpoint_paper", "TD3", "paper", 0, 0.97),
            run("td3_setpoint_paper_scratch", "TD3", "paper", 0, 0.98, hard=0.95, strict=0.995),
            run("td3_setpoint_paper_scratch", "TD3", "paper", 1, 0.96, hard=0.93, strict=0.98),
            run("td3_setpoint_kinematic_ft", "TD3", "kinematic", 0, 0.99),
            run("td3_setpoint_kinematic_scratch", "TD3", "kinematic", 0, 0.95),
            run("ppo_setpoint_kinematic", "PPO", "kinematic", 0, 0.96)]  # fmt: skip
    shipped = rr._ship(runs, tmp_path / "runs", {})
    assert shipped["setpoint paper"]["config"] == "td3_setpoint_paper"  # not the scratch run
    scratch = rr._ship_scratch(runs, tmp_path / "runs", {})
    assert scratch["setpoint paper"]["path"].endswith("td3_setpoint_paper_scratch.zip")
    assert (tmp_path / "models" / "td3_setpoint_paper_scratch.zip").read_text() == (
        "td3_setpoint_paper_scratch 0"
    )
    # kinematic: the fine-tune does not count, the old PPO run beats the new one: nothing ships
    assert scratch["setpoint kinematic"] == {
        "config": "ppo_setpoint_kinematic", "algo": "PPO", "seed": 0, "mode": "setpoint",
        "dynamics": "kinematic", "path": None,
        "validation": {"val hard": 0.96, "val random strict": 1.0},
    }  # fmt: skip
    assert not list((tmp_path / "models").glob("*kinematic_scratch.zip"))
    ceil = {("paper", "setpoint", "hard"): 0.967, ("kinematic", "setpoint", "hard"): 0.963,
            ("paper", "steer", "hard"): 0.992}  # fmt: skip
    text = "\n".join(rr._scratch_lines(runs, scratch, ceil))
    assert (
        "- TD3 setpoint paper, `td3_setpoint_paper_scratch` (2 seeds, fewer than 5: missed): "
        "`random` strict per seed 0.995, 0.980 (min 0.980: missed); `hard` mean 0.940 against "
        "0.947 (missed); sd 0.014 (met)" in text
    )
    assert "td3_setpoint_kinematic_ft" not in text
    assert "- SAC steer paper: no from-scratch config (missed)" in text
    assert "still `ppo_setpoint_kinematic` seed 0" in text
    # A better from-scratch run of another algorithm supersedes the shipped one: its zip and
    # its ONNX file go, the new zip takes their place.
    (tmp_path / "models" / "td3_setpoint_paper_scratch.onnx").write_text("graph")
    runs.append(run("sac_setpoint_paper_scratch", "SAC", "paper", 0, 0.99))
    scratch = rr._ship_scratch(runs, tmp_path / "runs", {})
    assert scratch["setpoint paper"]["path"].endswith("sac_setpoint_paper_scratch.zip")
    assert sorted(p.name for p in (tmp_path / "models").glob("*paper_scratch.*")) == [
        "sac_setpoint_paper_scratch.zip"
    ]


def _configs_dir():
    from pathlib import Path

    return Path(__file__).parents[1] / "baselines" / "configs"


def test_linear_schedule_strings(tmp_path):
    # RL Zoo's "lin_<v>": a linear decay from v to 0, saved with the model (PPO.load alone).
    from stable_baselines3 import PPO

    from truck_env.training.sb3_train import algo_kwargs

    hp, _ = algo_kwargs({"learning_rate": "lin_3e-4", "clip_range": "lin_0.2", "gamma": 0.9})
    assert hp["learning_rate"](1.0) == pytest.approx(3e-4)
    assert hp["learning_rate"](0.25) == pytest.approx(7.5e-5)
    assert hp["clip_range"](0.0) == 0.0 and hp["gamma"] == 0.9
    for bad in ("lin_", "lin_x", "exp_3e-4", "lin_-1", "lin_nan"):
        with pytest.raises(ValueError, match="hyperparams.learning_rate"):
            algo_kwargs({"learning_rate": bad})
    cfg_path = tmp_path / "lin.toml"
    cfg_path.write_text(CONFIG.replace("n_epochs = 2", 'n_epochs = 2\nlearning_rate = "lin_1e-3"'))
    train(load_config(cfg_path), out=tmp_path / "run", total_timesteps=2048)
    model = PPO.load(tmp_path / "run" / "model.zip", device="cpu")
    assert model.lr_schedule(1.0) == pytest.approx(1e-3)
    assert model.lr_schedule(0.5) == pytest.approx(5e-4)


def test_start_mix(tmp_path):
    """``[env] start_mix``: n of the sub-envs draw their starts from another box, in order
    after the others; a bad entry or too many sub-envs are errors naming the file."""
    from truck_env.training import sb3_train as training_sb3

    box = {"x": [-100, 100], "y": [40, 60], "alpha": [-90, 90], "beta": [-45, 45]}
    env = {"num_envs": 6, "action_mode": "setpoint", "start": "hard",
           "start_mix": {"envs": 2, "start": box}}  # fmt: skip
    venv = training_sb3.make_vec_env(env, 0)
    obs = venv.reset()
    assert obs.shape == (6, 4)
    ys = [i["y"] for i in venv.venv.reset_infos]
    assert all(40 <= y <= 60 for y in ys[4:])
    obs, rew, done, infos = venv.step(np.zeros((6, 1), np.float32))
    assert obs.shape == (6, 4) and rew.shape == (6,) and len(infos) == 6
    venv.close()
    again = training_sb3.make_vec_env(env, 0)
    assert [i["y"] for i in (again.reset(), again.venv.reset_infos)[1]] == ys
    again.close()
    head = 'algo = "PPO"\nseed = 0\ntotal_timesteps = 1\n[env]\nnum_envs = 4\n'
    p = tmp_path / "c.toml"
    mix = '[{ envs = 2, start = "random" }, { envs = 1, start = "hard" }]'
    p.write_text(head + f"start_mix = {mix}\n")
    assert len(load_config(p)["env"]["start_mix"]) == 2
    for bad, match in [
        ('start_mix = { envs = 4, start = "random" }\n', "leave start at least one"),
        ('start_mix = { envs = 0, start = "random" }\n', "integer >= 1"),
        ("start_mix = { envs = 1 }\n", "envs and start"),
        ("start_mix = { envs = 1, start = { z = [0, 1] } }\n", "unknown start_mix.start keys"),
    ]:
        p.write_text(head + bad)
        with pytest.raises(ValueError, match=match):
            load_config(p)


def test_mirror_replay_samples(tmp_path):
    # hyperparams.mirror: every sampled row is the stored one or its mirror image (x, alpha,
    # beta and the action negated, y and the n-step return kept), the env being exactly
    # mirror-symmetric; the saved model names SB3's own buffer class (TD3.load alone).
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.buffers import NStepReplayBuffer

    from truck_env import TruckTrailerEnv
    from truck_env.training.sb3_train import algo_kwargs

    hp, _ = algo_kwargs({"mirror": True, "n_steps": 4, "gamma": 0.9})
    assert "n_steps" not in hp and hp["replay_buffer_kwargs"] == {"n_steps": 4, "gamma": 0.9}
    assert issubclass(hp["replay_buffer_class"], NStepReplayBuffer)
    s = [30.0, 150.0, 20.0, -10.0]
    envs = [TruckTrailerEnv(action_mode="setpoint") for _ in range(2)]
    names = ("x", "y", "alpha", "beta")
    for e, st in zip(envs, (s, [-s[0], s[1], -s[2], -s[3]]), strict=True):
        box = {k: (v, v) for k, v in zip(names, st, strict=True)}
        e.reset(seed=0, options={"start": box})
    m = np.array([-1, 1, -1, -1], np.float32)
    for a in np.linspace(-1, 1, 25, dtype=np.float32):
        (o1, r1, *_), (o2, r2, *_) = envs[0].step([a]), envs[1].step([-a])
        assert np.array_equal(o1 * m, o2) and r1 == r2
    cfg_path = tmp_path / "mirror.toml"
    cfg_path.write_text(
        'algo = "TD3"\nseed = 1\ntotal_timesteps = 600\n[env]\nnum_envs = 4\n'
        'action_mode = "setpoint"\n[hyperparams]\nlearning_starts = 100\nbuffer_size = 2000\n'
        "n_steps = 4\nmirror = true\npolicy_kwargs = { net_arch = [8, 8] }\n"
    )
    cfg = load_config(cfg_path)
    hp, _ = algo_kwargs(cfg["hyperparams"])
    model = TD3("MlpPolicy", TruckTrailerEnv(action_mode="setpoint"), device="cpu", **hp)
    model.learn(300)
    buf = model.replay_buffer
    idx = np.arange(min(buf.pos, 200) - 8)
    torch.manual_seed(0)
    got = buf._get_samples(idx)
    ref = NStepReplayBuffer._get_samples(buf, idx)  # the same env indices: n_envs = 1
    flipped = (got.actions != ref.actions).flatten()
    assert 0 < int(flipped.sum()) < len(idx)
    mm = torch.as_tensor(m)
    for k in ("observations", "next_observations"):
        g, r = getattr(got, k), getattr(ref, k)
        assert torch.equal(g[flipped], r[flipped] * mm) and torch.equal(g[~flipped], r[~flipped])
    assert torch.equal(got.rewards, ref.rewards)
    assert torch.equal(got.actions[flipped], -ref.actions[flipped])
    train(cfg, out=tmp_path / "run")
    loaded = TD3.load(tmp_path / "run" / "model.zip", device="cpu")
    assert loaded.replay_buffer_class is NStepReplayBuffer


def _params(model) -> dict:
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def test_init_starts_from_the_model_and_evaluates_its_start(tmp_path, capsys):
    """``init`` (and ``truck-env train --trained-agent``): the run starts from the given
    model's parameters, evaluates that start at step 0 and then trains on; a model of another
    network is a ValueError naming the file."""
    import stable_baselines3 as sb3
    import torch

    from truck_env.cli import main
    from truck_env.training.sb3_train import make_vec_env, start_from

    base = tmp_path / "base.toml"
    base.write_text(OFF_POLICY.format(algo="TD3", extra=""))
    train(load_config(base), out=tmp_path / "a")
    a_zip = tmp_path / "a" / "model.zip"
    a = sb3.TD3.load(a_zip, device="cpu")

    # the config's init, relative to its directory; the start is the first evaluation
    (tmp_path / "cfgs").mkdir()
    ft = tmp_path / "cfgs" / "ft.toml"
    ft.write_text(
        OFF_POLICY.format(algo="TD3", extra="")
        .replace("seed = 1\n", 'seed = 1\ninit = "../a/model.zip"\n')
        .replace("total_timesteps = 600", "total_timesteps = 0")
    )
    cfg = load_config(ft)
    assert cfg["init"] == str(a_zip.resolve())
    s = train(cfg, out=tmp_path / "b")
    assert s["evaluations"][0]["timesteps"] == 0
    b = sb3.TD3.load(tmp_path / "b" / "model.zip", device="cpu")
    pa, pb = _params(a), _params(b)
    assert pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)
    # a run from scratch with the same seed starts elsewhere
    scratch = sb3.TD3("MlpPolicy", make_vec_env({"num_envs": 1}, 1), seed=1, device="cpu",
                      policy_kwargs={"net_arch": [16, 16]})  # fmt: skip
    ps = _params(scratch)
    assert not all(torch.equal(pa[k], ps[k]) for k in pa)
    start_from(scratch, a_zip)
    ps = _params(scratch)
    assert all(torch.equal(pa[k], ps[k]) for k in pa)

    # the CLI's --trained-agent, over a config without init, then trains on from the start
    out = tmp_path / "c"
    assert main(["train", str(base), "--trained-agent", str(a_zip), "--out", str(out),
                 "--timesteps", "400", "--eval-every", "400", "--no-progress"]) == 0  # fmt: skip
    rows = json.loads((out / "train.json").read_text())["evaluations"]
    assert [r["timesteps"] for r in rows] == [0, 400]

    # another network, a missing file
    wide = sb3.TD3("MlpPolicy", make_vec_env({"num_envs": 1}, 1), device="cpu",
                   policy_kwargs={"net_arch": [32]})  # fmt: skip
    with pytest.raises(ValueError, match="model.zip does not fit a TD3"):
        start_from(wide, a_zip)
    with pytest.raises(FileNotFoundError, match="init: model not found"):
        start_from(wide, tmp_path / "nope.zip")
    capsys.readouterr()
    assert main(["train", str(base), "--trained-agent", str(tmp_path / "nope.zip")]) == 2
    assert "nope.zip" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("init = 3", "init must be the path of an SB3 model .zip"),
        ('init = "model.pt"', "init must be the path"),
        ('init = "missing.zip"', "init: model not found"),
    ],
)
def test_bad_init(tmp_path, line, match):
    p = tmp_path / "c.toml"
    p.write_text(f'algo = "TD3"\nseed = 0\ntotal_timesteps = 1\n{line}\n')
    with pytest.raises(ValueError, match=match):
        load_config(p)
    (tmp_path / "m.zip").write_bytes(b"")
    p.write_text('algo = "DAgger"\nseed = 0\ntotal_timesteps = 1\ninit = "m.zip"\n')
    with pytest.raises(ValueError, match="not DAgger"):
        load_config(p)


def test_suite_labels_are_eval_suites_labels():
    from truck_env.training.schema import eval_suites, suite_labels

    for ev in ({}, {"suite": "hard"}, {"suites": ["hard", "random:strict", "grid:standard"]}):
        assert suite_labels(ev) == [lb for lb, _, _ in eval_suites(ev)]
    assert suite_labels({"suites": ["hard", "random:strict"]}) == ["hard", "random strict"]
