"""RLlib training for truck-env (the ``ray`` extra): ``build_algo_config``, ``train_rllib``
and ``load_policy`` (a checkpoint as an ``benchmark.Policy``). The env's registration with
RLlib is ``truck_env.integrations.rllib_env``.

``truck-env train --backend rllib CONFIG`` trains from a TOML config
(``baselines/configs/rllib_ppo_*.toml``, read by ``load_config``)::

    backend = "rllib"
    algo = "PPO"
    seed = 0
    total_timesteps = 500_000   # or: iterations = 100
    [env]          # env_config (TruckTrailerEnv arguments)
    [env_runners]  # AlgorithmConfig.env_runners(...)
    [training]     # PPOConfig.training(...): lr, gamma, lambda_, train_batch_size_per_learner,
                   # minibatch_size, num_epochs, clip_param, vf_clip_param, entropy_coeff
    [model]        # ray.rllib DefaultModelConfig: fcnet_hiddens, fcnet_activation, ...
    [eval]         # suite, episodes, seed: evaluated at the end, beside the fuzzy baseline

It writes ``--out`` (``runs/<config>-s<seed>``): ``checkpoint/`` (``Algorithm.save_to_path``),
``progress.csv`` (per iteration: env steps, mean episode return, wall time) and
``train.json``. ``load_policy(checkpoint)`` turns a checkpoint into an
``benchmark.Policy`` (the RLModule's ``forward_inference`` on the batched observations, the
action distribution's deterministic action, i.e. the Gaussian mean, clipped to [-1, 1]), so
``truck-env eval --policy module:function`` is not needed: ``evaluate(load_policy(ckpt),
suite)`` or ``truck-env train --backend rllib`` (which evaluates at the end) use the same
suites as ``truck-env eval``.
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.benchmark.resolve import Policy, resolve_policies
from truck_env.benchmark.runner import evaluate
from truck_env.integrations.rllib_env import ensure_ray, register
from truck_env.reporting.report import machine
from truck_env.training.schema import eval_kwargs, eval_suite
from truck_env.training.schema import load_rllib_config as load_config

__all__ = ["RLlibPolicy", "build_algo_config", "load_config", "load_policy", "train_rllib"]


def build_algo_config(cfg: dict[str, Any], seed: int | None = None):
    """The RLlib ``AlgorithmConfig`` of a loaded config."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    env_id = register()
    seed = int(cfg.get("seed", 0) if seed is None else seed)
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(env_id, env_config=dict(cfg.get("env", {})))
        .framework("torch")
        .env_runners(**cfg.get("env_runners", {}))
        .training(**cfg.get("training", {}))
        .rl_module(model_config=DefaultModelConfig(**cfg.get("model", {})))
        .debugging(seed=seed, log_level="ERROR")
    )


def _steps(result: dict[str, Any]) -> int:
    for where in (result, result.get("env_runners", {})):
        v = where.get("num_env_steps_sampled_lifetime")
        if v is not None:
            return int(v)
    return 0


def _module_path(checkpoint: str | os.PathLike[str]) -> Path:
    from ray.rllib.core import (
        COMPONENT_LEARNER,
        COMPONENT_LEARNER_GROUP,
        COMPONENT_RL_MODULE,
        DEFAULT_MODULE_ID,
    )

    p = Path(checkpoint).resolve()
    full = p / COMPONENT_LEARNER_GROUP / COMPONENT_LEARNER / COMPONENT_RL_MODULE / DEFAULT_MODULE_ID
    return full if full.is_dir() else p


class RLlibPolicy:
    """A trained RLModule as a batched deterministic policy: ``policy(obs (n, 4)) -> (n, 1)``.

    Pickles as its checkpoint path (the workers of ``evaluate_distributed`` reload it)."""

    def __init__(self, checkpoint: str | os.PathLike[str]):
        from ray.rllib.core.rl_module.rl_module import RLModule

        self.checkpoint = str(Path(checkpoint).resolve())
        self.module = RLModule.from_checkpoint(str(_module_path(self.checkpoint)))
        self.module.eval()
        self._dist = self.module.get_inference_action_dist_cls()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        import torch
        from ray.rllib.core.columns import Columns

        with torch.no_grad():
            batch = {Columns.OBS: torch.as_tensor(np.asarray(obs, dtype=np.float32))}
            out = self.module.forward_inference(batch)
            if Columns.ACTIONS in out:
                a = out[Columns.ACTIONS]
            else:
                logits = out[Columns.ACTION_DIST_INPUTS]
                a = self._dist.from_logits(logits).to_deterministic().sample()
        a = np.asarray(a.cpu().numpy(), dtype=np.float64).reshape(len(obs), -1)
        return np.clip(a, -1.0, 1.0)

    def __reduce__(self):
        return (type(self), (self.checkpoint,))


def load_policy(checkpoint: str | os.PathLike[str], mode: str = "setpoint", name: str = ""):
    """An ``evaluate.Policy`` acting with the RLModule saved in ``checkpoint`` (an
    ``Algorithm`` checkpoint or an RLModule directory) in action mode ``mode``."""
    act = RLlibPolicy(checkpoint)
    name = name or f"rllib:{Path(checkpoint).resolve().parent.name}"
    return Policy(name, mode, act, "rllib", {"checkpoint": act.checkpoint})


def train_rllib(
    cfg: dict[str, Any],
    *,
    seed: int | None = None,
    total_timesteps: int | None = None,
    iterations: int | None = None,
    out: str | os.PathLike[str] | None = None,
    evaluate_at_end: bool = True,
    verbose: int = 0,
) -> dict[str, Any]:
    """Trains one RLlib configuration (Ray must be up, or is started locally); saves the
    checkpoint and returns the summary written to ``train.json``."""
    ensure_ray()
    seed = int(cfg.get("seed", 0) if seed is None else seed)
    steps = int(cfg.get("total_timesteps", 0) if total_timesteps is None else total_timesteps)
    iters = int(cfg.get("iterations", 0) if iterations is None else iterations)
    run_dir = Path(out or f"runs/{cfg['name']}-s{seed}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    algo = build_algo_config(cfg, seed).build_algo()
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    try:
        while True:
            r = algo.train()
            row = {
                "iteration": int(r.get("training_iteration", len(rows) + 1)),
                "timesteps": _steps(r),
                "episode_return_mean": r.get("env_runners", {}).get("episode_return_mean"),
                "wall_s": round(time.perf_counter() - t0, 2),
            }
            rows.append(row)
            if verbose:
                print(row, flush=True)
            if (iters and len(rows) >= iters) or (steps and row["timesteps"] >= steps):
                break
            if not iters and not steps:
                break
        ckpt = run_dir / "checkpoint"
        algo.save_to_path(str(ckpt))
    finally:
        algo.stop()
    wall = time.perf_counter() - t0
    with open(run_dir / "progress.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summary: dict[str, Any] = {
        "config": {k: v for k, v in cfg.items() if k != "name"},
        "name": cfg["name"],
        "backend": "rllib",
        "seed": seed,
        "iterations": len(rows),
        "total_timesteps": rows[-1]["timesteps"],
        "wall_s": round(wall, 2),
        "machine": machine(),
        "progress": rows,
        "checkpoint": str(ckpt),
        "evaluation": None,
    }
    if evaluate_at_end:
        summary["evaluation"] = _evaluate_checkpoint(cfg, ckpt)
    (run_dir / "train.json").write_text(json.dumps(summary, indent=2))
    return summary


def _evaluate_checkpoint(cfg: dict[str, Any], ckpt: Path) -> dict[str, Any]:
    mode = cfg["env"].get("action_mode", "steer")
    policies = resolve_policies(["fuzzy"]) + [load_policy(ckpt, mode, "agent")]
    report = evaluate(policies, eval_suite(cfg["eval"]), **eval_kwargs(cfg["env"]))
    fuzzy, agent = (r["metrics"] for r in report["policies"])
    return {
        "suite": report["suite"]["name"],
        "n": agent["n"],
        "success_rate": agent["success_rate"],
        "success_ci95": agent["success_ci95"],
        "docking_error_mean": agent["docking_error_mean"],
        "fuzzy_success_rate": fuzzy["success_rate"],
    }


# --------------------------------------------------------------------------- evaluation
