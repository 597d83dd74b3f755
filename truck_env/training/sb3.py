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
import csv
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.evaluation.policy import resolve_policies, sb3_policy
from truck_env.evaluation.report import machine
from truck_env.evaluation.runner import evaluate
from truck_env.training.config import check_start_mix, eval_kwargs, eval_suites

#: Keys of ``[hyperparams]`` that are not the algorithm's constructor arguments (RL Zoo
#: style): ``reward_scale`` multiplies every reward the agent learns from (a fixed factor, no
#: running statistics, so the saved model acts on the plain env); ``noise_type`` ("normal" or
#: "ornstein-uhlenbeck") and ``noise_std`` make TD3's (or SAC's) ``action_noise``; for OU,
#: ``noise_theta`` (default 0.1) is the per-step pull to zero (correlation time 1 / theta
#: steps) and ``noise_std`` the stationary standard deviation. ``mirror = true`` (SAC, TD3):
#: every sampled minibatch row is, with probability 1/2, replaced by its mirror image (x,
#: alpha, beta and the action negated, y and the rewards kept), which the env's dynamics,
#: rewards and inner loops map exactly onto each other; see ``mirrored_buffer``.
EXTRA_HYPERPARAMS = ("reward_scale", "noise_type", "noise_std", "noise_theta", "mirror")

#: The mirror x -> -x, alpha -> -alpha, beta -> -beta on the observation (x, y, alpha, beta).
MIRROR = (-1.0, 1.0, -1.0, -1.0)


def mirrored_buffer(n_steps: int):
    """A replay buffer class (SB3's ``NStepReplayBuffer`` if ``n_steps > 1``, else
    ``ReplayBuffer``) whose samples are mirrored row by row with probability 1/2: the agent
    learns from both sides of every experience, so neither its critic nor its actor can keep
    a bias towards one side of the dock (without it the deterministic SAC and TD3 policies end
    at a systematic signed lateral offset of 3 to 5 and dock from one side only)."""
    import torch
    from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer

    base = NStepReplayBuffer if n_steps > 1 else ReplayBuffer

    class MirroredReplayBuffer(base):
        def _get_samples(self, batch_inds, env=None):
            s = super()._get_samples(batch_inds, env)
            flip = torch.rand(s.actions.shape[0], 1, device=s.actions.device) < 0.5
            m = torch.as_tensor(MIRROR, dtype=s.observations.dtype, device=s.observations.device)
            so = torch.where(flip, m, torch.ones_like(m))
            return s._replace(
                observations=s.observations * so,
                next_observations=s.next_observations * so,
                actions=torch.where(flip, -s.actions, s.actions),
            )

    return MirroredReplayBuffer


#: Hyperparameters that take an RL Zoo schedule string: ``"lin_3e-4"`` decays linearly from
#: 3e-4 at the start of training to 0 at its end (SB3's ``LinearSchedule``, saved with the
#: model, so ``PPO.load`` needs nothing else).
SCHEDULED = ("learning_rate", "clip_range", "clip_range_vf")


def schedule(name: str, value: Any) -> Any:
    """``value``, or the linear schedule a ``"lin_<float>"`` string names; another string is
    a ``ValueError`` naming the hyperparameter."""
    if not isinstance(value, str):
        return value
    head, _, num = value.partition("_")
    try:
        start = float(num)
    except ValueError:
        start = math.nan
    if head != "lin" or not math.isfinite(start) or start <= 0:
        raise ValueError(
            f"hyperparams.{name} = {value!r}: allowed a number or 'lin_<positive number>' "
            "(a linear decay to 0 over training)"
        )
    from stable_baselines3.common.utils import LinearSchedule

    return LinearSchedule(start, 0.0, 1.0)


def make_vec_env(env_cfg: dict[str, Any], seed: int, reward_scale: float = 1.0):
    from stable_baselines3.common.vec_env import VecMonitor

    from truck_env.integrations.sb3 import TruckTrailerVecEnv

    if env_cfg.get("start_mix"):
        mix, n_main = check_start_mix(env_cfg, "make_vec_env", "SB3")
        env_cfg = {k: v for k, v in env_cfg.items() if k != "start_mix"}
        venv = _concat(
            [TruckTrailerVecEnv(**{**env_cfg, "num_envs": n_main})]
            + [TruckTrailerVecEnv(**{**env_cfg, "num_envs": m["envs"], "start": m["start"]})
               for m in mix]
        )  # fmt: skip
    else:
        venv = TruckTrailerVecEnv(**{k: v for k, v in env_cfg.items() if k != "start_mix"})
    venv.seed(seed)
    venv = VecMonitor(venv)  # episode returns of the env's own reward
    if reward_scale != 1.0:
        venv = _scaled(venv, reward_scale)
    return venv


def _concat(venvs):
    """The sub-envs of several VecEnvs as one (in order); ``seed(s)`` seeds them s, s + n0, ..."""
    from stable_baselines3.common.vec_env import VecEnv

    class ConcatVecEnv(VecEnv):
        def __init__(self, venvs):
            self.venvs = venvs
            self.sizes = [v.num_envs for v in venvs]
            self.starts = np.cumsum([0] + self.sizes[:-1]).tolist()
            super().__init__(sum(self.sizes), venvs[0].observation_space, venvs[0].action_space)

        def seed(self, seed=None):
            for v, s0 in zip(self.venvs, self.starts, strict=True):
                v.seed(None if seed is None else seed + s0)
            return [None] * self.num_envs

        def reset(self):
            obs = np.concatenate([v.reset() for v in self.venvs])
            self.reset_infos = [i for v in self.venvs for i in v.reset_infos]
            return obs

        def step_async(self, actions):
            for v, s0, n in zip(self.venvs, self.starts, self.sizes, strict=True):
                v.step_async(actions[s0 : s0 + n])

        def step_wait(self):
            outs = [v.step_wait() for v in self.venvs]
            self.reset_infos = [i for v in self.venvs for i in v.reset_infos]
            return (
                np.concatenate([o[0] for o in outs]),
                np.concatenate([o[1] for o in outs]),
                np.concatenate([o[2] for o in outs]),
                [i for o in outs for i in o[3]],
            )

        def close(self):
            for v in self.venvs:
                v.close()

        def _split(self, indices):
            idx = range(self.num_envs) if indices is None else (
                [indices] if isinstance(indices, int) else list(indices))  # fmt: skip
            out = []
            for v, s0, n in zip(self.venvs, self.starts, self.sizes, strict=True):
                own = [i - s0 for i in idx if s0 <= i < s0 + n]
                if own:
                    out.append((v, own))
            return out

        def get_attr(self, name, indices=None):
            return [x for v, own in self._split(indices) for x in v.get_attr(name, own)]

        def set_attr(self, name, value, indices=None):
            for v, own in self._split(indices):
                v.set_attr(name, value, own)

        def env_method(self, name, *args, indices=None, **kwargs):
            return [x for v, own in self._split(indices)
                    for x in v.env_method(name, *args, indices=own, **kwargs)]  # fmt: skip

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [x for v, own in self._split(indices)
                    for x in v.env_is_wrapped(wrapper_class, own)]  # fmt: skip

    return ConcatVecEnv(venvs)


def _scaled(venv, scale: float):
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ScaleReward(VecEnvWrapper):
        """Rewards times a fixed factor; observations, dones and infos untouched."""

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            return obs, rewards * np.float32(scale), dones, infos

    return ScaleReward(venv)


def algo_kwargs(hyperparams: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """The algorithm's constructor arguments from ``[hyperparams]`` and the reward scale."""
    hp = dict(hyperparams)
    scale = float(hp.pop("reward_scale", 1.0))
    noise_type = hp.pop("noise_type", None)
    noise_std = hp.pop("noise_std", None)
    theta = float(hp.pop("noise_theta", 0.1))
    if hp.pop("mirror", False):  # the n-step returns then come from the buffer's own kwargs
        n = int(hp.pop("n_steps", 1))
        hp["replay_buffer_class"] = mirrored_buffer(n)
        if n > 1:
            hp["replay_buffer_kwargs"] = {"n_steps": n, "gamma": float(hp.get("gamma", 0.99))}
    if noise_type is not None or noise_std is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        kind = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
        if (noise_type or "normal") not in kind:
            raise ValueError(f"noise_type must be one of {', '.join(kind)}, got {noise_type!r}")
        std = float(0.1 if noise_std is None else noise_std)
        if noise_type == "ornstein-uhlenbeck":  # x' = x - theta x + sigma eps (dt = 1)
            sigma = std * np.sqrt(2 * theta - theta**2)
            hp["action_noise"] = OrnsteinUhlenbeckActionNoise(
                np.zeros(1), sigma * np.ones(1), theta=theta, dt=1.0
            )
        else:
            hp["action_noise"] = NormalActionNoise(np.zeros(1), std * np.ones(1))
    for name in SCHEDULED:
        if name in hp:
            hp[name] = schedule(name, hp[name])
    return hp, scale


class SuiteEval:
    """Evaluates a model on the ``[eval]`` table's fixed suites (``suites = ["hard",
    "random:strict"]``, each with the env's or its own tolerance), beside the fuzzy baseline on
    the same cases."""

    def __init__(self, env_cfg: dict[str, Any], eval_cfg: dict[str, Any]):
        self.mode = env_cfg.get("action_mode", "setpoint")
        base = eval_kwargs(env_cfg)
        self.suites = []
        for label, suite, tol in eval_suites(eval_cfg):
            kw = dict(base)
            if tol:
                kw.update(tolerance=tol, tol_x=None, tol_alpha=None)
            self.suites.append((label, suite, kw))
        self.label, self.suite, self.kw = self.suites[0]
        self._evaluate, self._policy = evaluate, sb3_policy
        self.fuzzy_all = {
            label: evaluate(resolve_policies(["fuzzy"]), suite, **kw)["policies"][0]["metrics"]
            for label, suite, kw in self.suites
        }
        self.fuzzy = self.fuzzy_all[self.label]

    def all(self, model) -> dict[str, dict[str, Any]]:
        """Metrics per suite label."""
        pol = self._policy(model, self.mode, "agent")
        return {
            label: self._evaluate([pol], suite, **kw)["policies"][0]["metrics"]
            for label, suite, kw in self.suites
        }

    def row(self, model, timesteps: int, t0: float) -> tuple[dict[str, Any], dict, float]:
        """One evaluation of ``model``: the learning-curve row (``timesteps``, the wall time
        since ``t0``, the first suite's rate and interval, the fuzzy baseline's, every suite's
        rate), the metrics per suite, and the score a best checkpoint is chosen by (the mean
        rate over the suites)."""
        per = self.all(model)
        m = per[self.label]
        row = {
            "timesteps": timesteps,
            "wall_s": round(time.perf_counter() - t0, 2),
            "success_rate": m["success_rate"],
            "ci_low": m["success_ci95"][0],
            "ci_high": m["success_ci95"][1],
            "fuzzy_success_rate": self.fuzzy["success_rate"],
        }
        if len(per) > 1:  # every suite's rate, the first's again under its label
            row.update({f"success {k}": v["success_rate"] for k, v in per.items()})
        return row, per, float(np.mean([v["success_rate"] for v in per.values()]))

    def __call__(self, model) -> dict[str, Any]:
        """Metrics on the first suite."""
        report = self._evaluate([self._policy(model, self.mode, "agent")], self.suite, **self.kw)
        return report["policies"][0]["metrics"]


def write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    """The learning curve as CSV, one column per key any row has (in first-seen order)."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def write_summary(config, seed, timesteps, wall, rows, suite_eval, run_dir: Path) -> dict:
    """The run summary, written to ``train.json`` (the same keys for every algorithm)."""
    summary = {
        "config": {k: v for k, v in config.items() if k != "name"},
        "name": config["name"],
        "seed": seed,
        "total_timesteps": int(timesteps),
        "wall_s": round(wall, 2),
        "machine": machine(),
        "evaluations": rows,
        "fuzzy": None if suite_eval is None else suite_eval.fuzzy["success_rate"],
        "fuzzy_all": None
        if suite_eval is None
        else {k: v["success_rate"] for k, v in suite_eval.fuzzy_all.items()},
        "model": str(run_dir / "model.zip"),
    }
    (run_dir / "train.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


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


def _callback(
    run_dir: Path,
    suite_eval: SuiteEval | None,
    every: int,
    n_envs: int,
    t0: float,
    at_start: bool = False,
):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

    class EvalOnSuite(BaseCallback):
        def __init__(self):
            super().__init__()
            self.best = -1.0
            self.rows: list[dict[str, Any]] = []
            self.next_at = every

        def _evaluate(self) -> None:
            row, per, score = suite_eval.row(self.model, self.num_timesteps, t0)
            self.rows.append(row)
            for k, v in per.items():
                self.logger.record(f"eval/success {k}", v["success_rate"])
                self.logger.record(f"eval/fuzzy {k}", suite_eval.fuzzy_all[k]["success_rate"])
            write_rows(run_dir / "evaluations.csv", self.rows)
            if score > self.best:  # the mean over the eval suites
                self.best = score
                self.model.save(run_dir / "best_model.zip")

        def _on_training_start(self) -> None:
            if at_start and suite_eval is not None:  # the start of a fine-tune, at step 0
                self._evaluate()

        def _on_step(self) -> bool:
            if suite_eval is not None and every > 0 and self.num_timesteps >= self.next_at:
                self.next_at += every
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            if suite_eval is not None and (
                not self.rows or self.rows[-1]["timesteps"] != self.num_timesteps
            ):
                self._evaluate()

    ckpt = CheckpointCallback(
        save_freq=max(every // n_envs, 1) if every > 0 else 10**9,
        save_path=str(run_dir / "checkpoints"),
        name_prefix="model",
    )
    evalcb = EvalOnSuite()
    return CallbackList([evalcb, ckpt]), evalcb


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
    venv = make_vec_env(env_cfg, seed, scale)
    algo = getattr(sb3, config["algo"])
    model = algo("MlpPolicy", venv, seed=seed, verbose=verbose, tensorboard_log=tensorboard,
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
    cb, evalcb = _callback(run_dir, suite_eval, every, env_cfg["num_envs"], t0,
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
