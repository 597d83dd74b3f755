"""Ray: RLlib PPO on the env, a Tune sweep, distributed evaluation (one local Ray, 2 CPUs)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import ray  # the ray extra: CI installs it, so these tests never skip

from truck_env.benchmark import evaluate, make_suite, resolve_policies


@pytest.fixture(scope="module")
def ray_local():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def test_import_truck_env_does_not_import_ray():
    code = (
        "import sys, truck_env, truck_env.benchmark, truck_env.training.sb3_train, truck_env.cli, "
        "truck_env.training.ray_tune, truck_env.training.schema; "
        "print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _rllib_cfg(mode: str) -> dict:
    return {
        "name": f"rllib_{mode}",
        "algo": "PPO",
        "seed": 0,
        "iterations": 1,
        "env": {"action_mode": mode},
        "env_runners": {
            "num_env_runners": 0,
            "num_envs_per_env_runner": 4,
            "gym_env_vectorize_mode": "vector_entry_point",
            "rollout_fragment_length": 64,
        },
        "training": {"train_batch_size_per_learner": 256, "minibatch_size": 64, "num_epochs": 1},
        "model": {"fcnet_hiddens": [16, 16]},
        "eval": {"suite": "paper"},
    }


def test_rllib_ppo_iteration_setpoint(ray_local, tmp_path):
    from truck_env.training.rllib_train import load_policy, train_rllib

    s = train_rllib(_rllib_cfg("setpoint"), out=tmp_path / "run")
    assert s["iterations"] == 1 and s["total_timesteps"] >= 256
    assert (tmp_path / "run" / "checkpoint").is_dir()
    assert (tmp_path / "run" / "train.json").is_file()
    e = s["evaluation"]
    assert e["n"] == len(make_suite("paper")) and 0.0 <= e["success_rate"] <= 1.0
    assert e["fuzzy_success_rate"] == 1.0
    # The checkpoint's policy: deterministic, batched, in [-1, 1].
    p = load_policy(s["checkpoint"], "setpoint")
    obs = np.random.default_rng(0).uniform(-1, 1, (7, 4)).astype(np.float32)
    a = p.act(obs)
    assert a.shape == (7, 1) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, p.act(obs))
    # A row alone and inside a batch of 7 may take different BLAS/SIMD paths (AVX-512 vs AVX2,
    # blocking by batch size), so the same MLP agrees only to float32 rounding, not bit for bit.
    np.testing.assert_allclose(a[2:3], p.act(obs[2:3]), rtol=1e-5, atol=1e-6)


def test_rllib_config_files_load():
    from truck_env.training.rllib_train import build_algo_config, load_config

    for mode in ("setpoint", "steer"):
        cfg = load_config(f"baselines/configs/rllib_ppo_{mode}_paper.toml")
        assert cfg["env"]["action_mode"] == mode
        algo_cfg = build_algo_config(cfg)
        assert algo_cfg.env == "truck_env/TruckTrailer-v0"
        assert algo_cfg.enable_rl_module_and_learner
        assert algo_cfg.enable_env_runner_and_connector_v2


def test_register_vector_creator():
    from ray.tune.registry import ENV_CREATOR, _global_registry

    from truck_env.integrations.rllib_env import register
    from truck_env.vector import TruckTrailerVectorEnv

    register()
    creator = _global_registry.get(ENV_CREATOR, "truck_env/TruckTrailer-v0")
    assert creator({"action_mode": "steer"}).action_mode == "steer"
    v = creator({"action_mode": "setpoint", "num_envs": 3})
    assert isinstance(v, TruckTrailerVectorEnv) and v.num_envs == 3


def test_eval_ray_equals_local(ray_local):
    from truck_env.benchmark.distributed import evaluate_distributed

    suite = make_suite("grid")
    pols = resolve_policies(["fuzzy", "flc-t"])
    local = evaluate(pols, suite, dynamics=("paper", "kinematic"), progress=False)
    dist = evaluate_distributed(pols, suite, dynamics=("paper", "kinematic"), shards=3)
    assert dist == local  # the whole report, case by case
    for a, b in zip(local["policies"], dist["policies"], strict=True):
        assert [e["case"] for e in b["episodes"]] == list(range(len(suite)))
        assert a["episodes"] == b["episodes"]


def test_eval_ray_with_perturbations_equals_local(ray_local):
    """Each shard seeds its cases' noise by their suite index: the same report as one
    process, whatever the split."""
    from truck_env.benchmark.distributed import evaluate_distributed

    suite = make_suite("grid")
    pols = resolve_policies(["fuzzy"])
    kw = dict(obs_noise={"x": 2.0, "alpha": 4.0}, steer_rate=4.0, params={"trailer_length": 6.0})
    local = evaluate(pols, suite, progress=False, noise_seed=3, **kw)
    dist = evaluate_distributed(pols, suite, shards=3, noise_seed=3, **kw)
    assert dist == local
    assert local["config"]["obs_noise"] == [2.0, 0.0, 4.0, 0.0]
    other = evaluate(pols, suite, progress=False, noise_seed=4, **kw)
    assert local["policies"][0]["episodes"] != other["policies"][0]["episodes"]


def test_eval_ray_cli(ray_local, tmp_path, capsys):
    from truck_env.cli import main

    local, dist = tmp_path / "local.json", tmp_path / "ray.json"
    args = ["eval", "--policy", "fuzzy", "--suite", "random", "--episodes", "40", "--no-progress"]
    assert main([*args, "--json", str(local)]) == 0
    assert main([*args, "--json", str(dist), "--ray"]) == 0
    assert json.loads(local.read_text()) == json.loads(dist.read_text())


def test_tune_sweep_two_trials(ray_local, tmp_path):
    from truck_env.training.ray_tune import load_sweep, run_sweep

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(
        'base = "baselines/configs/ppo_setpoint_paper.toml"\n'
        "total_timesteps = 2048\n"
        "[search]\n"
        "seed = [0, 1]\n"
        '"hyperparams.n_steps" = 128\n'
        '"hyperparams.batch_size" = 256\n'
        '"hyperparams.n_epochs" = 1\n'
        '"env.num_envs" = 8\n'
        '"env.start_mix.envs" = 4\n'  # the base config's mix takes 32 of its 64 sub-envs
        "[eval]\n"
        'suite = "paper"\n'
    )
    sweep = load_sweep(cfg)
    t = run_sweep(sweep, out=tmp_path / "sweeps", verbose=0)
    d = tmp_path / "sweeps" / "tiny"
    assert [r["status"] for r in t["trials"]] == ["ok", "ok"]
    assert sorted(r["seed"] for r in t["trials"]) == [0, 1]
    assert all(r["timesteps"] >= 2048 for r in t["trials"])
    for f in ("results.csv", "results.json", "results.md"):
        assert (d / f).is_file()
    rows = (d / "results.csv").read_text().splitlines()
    assert rows[0].startswith("trial,status,") and len(rows) == 3
    md = (d / "results.md").read_text()
    assert "| policy | dynamics | success |" in md and "seed=0" in md and "seed=1" in md
    j = json.loads((d / "results.json").read_text())
    assert j["report"]["policies"][0]["name"] == "fuzzy"
    assert len(j["report"]["comparisons"]) == 2
    # Resuming a finished sweep runs nothing again and gives the same table.
    t2 = run_sweep(sweep, out=tmp_path / "sweeps", resume=True, verbose=0)
    assert [r["trial"] for r in t2["trials"]] == [r["trial"] for r in t["trials"]]
    assert [r["success_rate"] for r in t2["trials"]] == [r["success_rate"] for r in t["trials"]]
