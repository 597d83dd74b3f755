"""Stable-Baselines3 agents on the batched env, from small TOML configs (``truck-env train``).

A config (see ``baselines/configs/``) says what is trained, with which seed and budget::

    # PPO learning the beta' setpoint (FLC_C inside), paper dynamics.
    algo = "PPO"
    seed = 0
    total_timesteps = 500_000

    [env]                      # TruckTrailerVecEnv arguments
    num_envs = 16
    action_mode = "setpoint"
    dynamics = "paper"

    [hyperparams]              # passed to the algorithm's constructor
    n_steps = 256
    policy_kwargs = { net_arch = [64, 64] }

    [eval]                     # periodic evaluation on a fixed suite, beside the fuzzy baseline
    suite = "random"
    episodes = 500
    seed = 12345
    every = 50_000

Training writes into ``--out`` (default ``runs/<config>-s<seed>``): ``model.zip`` (final),
``best_model.zip`` (best periodic success), ``checkpoints/``, ``evaluations.csv`` (timesteps,
wall time, success rate with its Wilson interval, the fuzzy baseline's on the same cases) and
``train.json`` (config, seed, steps, wall time, machine). ``--tensorboard DIR`` logs there too.

Models act on the plain env's observations (no normalisation wrapper), so
``PPO.load("model.zip").predict(obs)`` (``SAC.load``, ``TD3.load``) works with SB3 alone;
``reward_scale`` in ``[hyperparams]`` scales only what the agent learns from; ``start_mix`` in
``[env]`` (``{ envs = n, start = box }`` or a list of them) has n of the sub-envs draw their
starts from another box (training only: the evaluations keep their suites).
"""

from __future__ import annotations

import copy
import os
import time
from pathlib import Path
from typing import Any

from truck_env.training.callbacks import SuiteEval, eval_callback, write_summary
from truck_env.training.env_util import make_vec_env
from truck_env.training.hyperparams import algo_kwargs

__all__ = ["algo_kwargs", "make_vec_env", "start_from", "train"]


def start_from(model, init: str | os.PathLike[str]) -> None:
    """Loads ``init``'s parameters (policy and optimisers) into ``model``: ``FileNotFoundError``
    if it is missing, ``ValueError`` naming it if its algorithm or network differ."""
    p = Path(init)
    if not p.is_file():
        raise FileNotFoundError(f"init: model not found: {p}")
    try:
        model.set_parameters(str(p), exact_match=True, device="cpu")
    except (KeyError, RuntimeError, ValueError) as e:
        raise ValueError(
            f"init: {p} does not fit a {type(model).__name__} with this config's network: {e}"
        ) from None


def train(
    config: dict[str, Any],
    *,
    seed: int | None = None,
    total_timesteps: int | None = None,
    out: str | os.PathLike[str] | None = None,
    tensorboard: str | None = None,
    progress: bool = False,
    evaluate_every: int | None = None,
    verbose: int = 0,
    init: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Trains one configuration; returns the run summary written to ``train.json``.
    ``algo = "DAgger"`` configs go to ``training.distill.train_dagger``.

    ``init`` (or the config's ``init``): an SB3 model zip of the same algorithm and network
    whose parameters the run starts from (RL Zoo's ``--trained-agent``: fine-tuning, e.g. on
    other dynamics); that start is evaluated at step 0, so a fine-tune that only degrades keeps
    it as its best checkpoint."""
    if config["algo"] == "DAgger":
        if init is not None:
            raise ValueError("init (--trained-agent): DAgger distils the planner from scratch")
        from truck_env.training.distill import train_dagger

        return train_dagger(config, seed=seed, total_timesteps=total_timesteps, out=out,
                            verbose=verbose)  # fmt: skip
    import stable_baselines3 as sb3
    import torch

    seed = int(config["seed"] if seed is None else seed)
    steps = int(config["total_timesteps"] if total_timesteps is None else total_timesteps)
    run_dir = Path(out or f"runs/{config['name']}-s{seed}")
    run_dir.mkdir(parents=True, exist_ok=True)
    env_cfg = dict(config["env"])
    env_cfg.setdefault("num_envs", 16)
    torch.set_num_threads(1)
    # a deep copy: SB3 writes into policy_kwargs (SAC adds use_sde), the config stays as read
    hp, scale = algo_kwargs(copy.deepcopy(config["hyperparams"]))
    from truck_env.training.symmetric import odd_policy

    # a mirror-equivariant actor with odd_actor = true (training.symmetric), else SB3's MLP
    policy: Any = odd_policy(config["algo"], hp) or "MlpPolicy"
    venv = make_vec_env(env_cfg, seed, scale)
    algo = getattr(sb3, config["algo"])
    model = algo(policy, venv, seed=seed, verbose=verbose, tensorboard_log=tensorboard,
                 device="cpu", **hp)  # fmt: skip
    if "replay_buffer_class" in hp:  # saved models name SB3's own buffer class (SB3 alone loads)
        model.replay_buffer_class = type(model.replay_buffer).__mro__[1]
    init = init if init is not None else config.get("init")
    if init is not None:
        start_from(model, init)
    ev = config.get("eval", {})
    every = int(ev.get("every", 0) if evaluate_every is None else evaluate_every)
    suite_eval = SuiteEval(env_cfg, ev) if ev or evaluate_every else None
    t0 = time.perf_counter()
    cb, evalcb = eval_callback(run_dir, suite_eval, every, env_cfg["num_envs"], t0,
                           at_start=init is not None)  # fmt: skip
    model.learn(total_timesteps=steps, callback=cb, progress_bar=progress and _has_bar())
    wall = time.perf_counter() - t0
    model.save(run_dir / "model.zip")
    summary = write_summary(config, seed, model.num_timesteps, wall, evalcb.rows, suite_eval,
                            run_dir)  # fmt: skip
    venv.close()
    return summary


def _has_bar() -> bool:
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True
