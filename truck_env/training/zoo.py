"""RL Zoo hyperparameter files from the training configs (``python -m truck_env.training.zoo``).

The TOML configs in ``baselines/configs/`` are the one home of every recipe; ``hyperparams/
ppo.yml``, ``sac.yml`` and ``td3.yml`` are generated from them in the RL Zoo's own format (one
entry per env id, ``env_kwargs`` for the task, ``n_envs``, ``n_timesteps``, ``policy_kwargs``
as a Python string) so that::

    python -m rl_zoo3.train --algo td3 --env truck_env/TruckTrailerSetpoint-v0 \\
        --gym-packages truck_env -conf hyperparams/td3.yml --eval-freq -1

trains the documented recipe. ``python -m truck_env.training.zoo`` rewrites the files,
``--check`` exits 1 if a committed file differs from a fresh generation (the test suite runs
it). The RL Zoo reads one entry per env id and file, so each (mode, dynamics) has its own
registered id (``truck_env.config.ENV_VARIANTS``); ``truck_env/TruckTrailer-v0``'s entry is
the setpoint-mode, paper-dynamics recipe with the mode in its ``env_kwargs``.

What the Zoo has no key for comes from this module, named in the files by import path:

- ``StartMix`` (``env_wrapper``): a config's ``[env] start_mix`` (n of the sub-envs on another
  start box) becomes a per-episode draw, the box taken with probability n / num_envs;
- ``MirroredReplayBuffer`` / ``MirroredNStepReplayBuffer`` (``replay_buffer_class``):
  ``mirror = true`` (``training.hyperparams.mirrored_buffer``);
- ``SuiteCheckpoint`` (``callback``): the ``[eval]`` table; evaluates the model on the fixed
  suites every ``every`` steps and saves the best mean success as ``best_model.zip`` in the
  run's log folder (what ``rl_zoo3.enjoy --load-best`` loads; ``--eval-freq -1`` turns off the
  Zoo's own reward-based ``EvalCallback``, which writes the same file).

Training through the Zoo uses its ``DummyVecEnv`` of single envs and its seeding, so its runs
are the same recipe but not the same bits as ``truck-env train`` / ``run_results.py``.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from truck_env.config import ENV_ID, ENV_VARIANTS, parse_start
from truck_env.training.schema import load_config

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "baselines" / "configs"
HYPERPARAMS = ROOT / "hyperparams"

#: Per RL Zoo file, the config each env id's entry is generated from (from scratch only: no
#: ``init``, no DAgger). ``truck_env/TruckTrailer-v0`` carries the setpoint paper recipe.
ZOO: dict[str, dict[str, str]] = {
    "ppo": {
        ENV_ID: "ppo_setpoint_paper_scratch",
        "truck_env/TruckTrailerSetpoint-v0": "ppo_setpoint_paper_scratch",
        "truck_env/TruckTrailerSetpointKinematic-v0": "ppo_setpoint_kinematic_scratch",
        "truck_env/TruckTrailerSteer-v0": "ppo_steer_paper_scratch",
    },
    "sac": {
        ENV_ID: "sac_setpoint_paper_scratch",
        "truck_env/TruckTrailerSetpoint-v0": "sac_setpoint_paper_scratch",
        "truck_env/TruckTrailerSetpointKinematic-v0": "sac_setpoint_kinematic_scratch",
        "truck_env/TruckTrailerSteer-v0": "sac_steer_paper_scratch",
    },
    "td3": {
        ENV_ID: "td3_setpoint_paper_scratch",
        "truck_env/TruckTrailerSetpoint-v0": "td3_setpoint_paper_scratch",
        "truck_env/TruckTrailerSetpointKinematic-v0": "td3_setpoint_kinematic_scratch",
    },
}

_MODULE = "truck_env.training.zoo"  # not __name__: the files name it under -m too
_BUFFER = "importlib.import_module('truck_env.training.zoo').{}"


def zoo_entry(cfg: dict[str, Any], env_id: str) -> dict[str, Any]:
    """One RL Zoo entry (the hyperparameters of ``env_id`` in ``<algo>.yml``) from a loaded
    SB3 config; ``ValueError`` naming the config for what the Zoo cannot hold."""
    name = cfg.get("name", "config")
    if cfg["algo"] not in ("PPO", "SAC", "TD3") or "init" in cfg:
        raise ValueError(f"{name}: the RL Zoo files hold from-scratch SB3 recipes only")
    env = dict(cfg["env"])
    mode, dyn = env.get("action_mode", "steer"), env.get("dynamics", "paper")
    want = ENV_VARIANTS.get(env_id)
    if want is not None and (want["action_mode"], want["dynamics"]) != (mode, dyn):
        raise ValueError(f"{name}: {mode} {dyn} under {env_id}, which is {want}")
    n_envs = int(env.pop("num_envs", 16))
    mix = env.pop("start_mix", None)
    env_kwargs = {"action_mode": mode, "dynamics": dyn, **env}
    hp = copy.deepcopy(cfg["hyperparams"])
    out: dict[str, Any] = {
        "env_kwargs": env_kwargs,
        "n_envs": n_envs,
        "n_timesteps": int(cfg["total_timesteps"]),
        "policy": "MlpPolicy",
        "normalize": False,
    }
    if mix is not None:
        items = [mix] if isinstance(mix, dict) else mix
        out["env_wrapper"] = [{f"{_MODULE}.StartMix": {"mix": [
            {"fraction": m["envs"] / n_envs, "start": m["start"]} for m in items
        ]}}]  # fmt: skip
    for key in ("reward_scale", "noise_theta"):
        if key in hp:
            raise ValueError(f"{name}: hyperparams.{key} has no RL Zoo counterpart")
    if "odd_actor" in hp:  # (symmetric imports torch: only for the configs that name it)
        from truck_env.training.symmetric import odd_policy

        try:
            cls = odd_policy(cfg["algo"], hp)
        except ValueError as e:
            raise ValueError(f"{name}: {e}") from None
        if cls is not None:  # the Zoo imports a dotted policy name
            out["policy"] = f"{cls.__module__}.{cls.__qualname__}"
    if hp.pop("mirror", False):
        n = int(hp.pop("n_steps", 1))
        cls = "MirroredNStepReplayBuffer" if n > 1 else "MirroredReplayBuffer"
        hp["replay_buffer_class"] = _BUFFER.format(cls)
        if n > 1:
            hp["replay_buffer_kwargs"] = f"dict(n_steps={n}, gamma={float(hp.get('gamma', 0.99))})"
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = _py(hp["policy_kwargs"])
    out.update(hp)
    ev = cfg.get("eval") or {}
    if ev:
        out["callback"] = [{f"{_MODULE}.SuiteCheckpoint": {
            "env": {k: v for k, v in env_kwargs.items() if k != "start"},
            "suites": list(ev.get("suites") or [ev.get("suite", "random")]),
            "episodes": int(ev.get("episodes", 500)),
            "seed": int(ev.get("seed", 12345)),
            "every": int(ev.get("every", 0)),
        }}]  # fmt: skip
    return out


def _py(v: Any) -> str:
    """A policy_kwargs value as the Python expression the RL Zoo evaluates."""
    if isinstance(v, dict):
        return "dict(" + ", ".join(f"{k}={_py(x)}" for k, x in v.items()) + ")"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_py(x) for x in v) + "]"
    return repr(v)


def generate(configs: Path = CONFIGS) -> dict[str, str]:
    """The text of every RL Zoo file (``{"ppo.yml": text, ...}``)."""
    import yaml

    out = {}
    for algo, entries in ZOO.items():
        body = {env_id: zoo_entry(load_config(configs / f"{cfg}.toml"), env_id)
                for env_id, cfg in entries.items()}  # fmt: skip
        head = "".join(
            f"# {env_id}: baselines/configs/{cfg}.toml\n" for env_id, cfg in entries.items()
        )
        out[f"{algo}.yml"] = (
            "# Generated by `python -m truck_env.training.zoo` from the training configs; do not\n"
            "# edit (change the TOML config and regenerate). RL Zoo format:\n"
            f"#   python -m rl_zoo3.train --algo {algo} --env <env id> \\\n"
            f"#       --gym-packages truck_env -conf hyperparams/{algo}.yml --eval-freq -1\n"
            + head
            + yaml.safe_dump(body, sort_keys=False, default_flow_style=None, width=1000)
        )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m truck_env.training.zoo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--out", default=str(HYPERPARAMS), help="folder of the RL Zoo files")
    p.add_argument("--check", action="store_true", help="exit 1 if a file differs, write none")
    args = p.parse_args(argv)
    out = Path(args.out)
    files = generate()
    stale = [n for n, t in files.items()
             if not (out / n).is_file() or (out / n).read_text() != t]  # fmt: skip
    if args.check:
        if stale:
            print(f"stale RL Zoo files in {out}: {', '.join(stale)} (python -m "
                  "truck_env.training.zoo regenerates them)", file=sys.stderr)  # fmt: skip
            return 1
        print(f"{', '.join(files)} in {out} match the configs")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    for n, t in files.items():
        tmp = out / f".{n}.tmp"
        tmp.write_text(t)
        tmp.replace(out / n)
    print(f"wrote {', '.join(files)} to {out}")
    return 0


class StartMix(gym.Wrapper):
    """Per episode, the start box ``mix[i]["start"]`` with probability ``mix[i]["fraction"]``,
    else the env's own ``start``: ``[env] start_mix`` for envs built one at a time (the RL
    Zoo's). The draw uses a generator seeded from the first ``reset(seed=...)``; a reset that
    names its own ``state`` or ``start`` in ``options`` is passed through."""

    def __init__(self, env: gym.Env, mix: list[dict[str, Any]]):
        super().__init__(env)
        if not isinstance(mix, list) or not mix:
            raise ValueError(f"StartMix: mix must be a non-empty list, got {mix!r}")
        self.boxes, self.cum = [], []
        total = 0.0
        for m in mix:
            if not isinstance(m, dict) or set(m) != {"fraction", "start"}:
                raise ValueError(f"StartMix: mix entries take fraction and start, got {m!r}")
            f = m["fraction"]
            if isinstance(f, bool) or not isinstance(f, int | float) or not 0 <= f <= 1:
                raise ValueError(f"StartMix: fraction must be in [0, 1], got {f!r}")
            parse_start(m["start"], name="StartMix.start")
            total += float(f)
            self.boxes.append(m["start"])
            self.cum.append(total)
        if total > 1 + 1e-12:
            raise ValueError(f"StartMix: the fractions sum to {total}, at most 1")
        self._rng = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(None if seed is None else [seed, 0x57A7])
        opts = dict(options or {})
        if "state" not in opts and "start" not in opts:
            u = self._rng.random()
            i = int(np.searchsorted(self.cum, u, side="right"))
            if i < len(self.boxes):
                opts["start"] = self.boxes[i]
        return self.env.reset(seed=seed, options=opts or None)


def _suite_checkpoint():
    from stable_baselines3.common.callbacks import BaseCallback

    from truck_env.training.callbacks import SuiteEval

    class SuiteCheckpoint(BaseCallback):
        """The config's ``[eval]`` for RL Zoo runs: every ``every`` steps (and at the end),
        the mean success on ``suites`` (``"hard"``, ``"random:strict"``, ...; ``episodes``
        cases each, ``seed``) under the task ``env`` (``action_mode``, ``dynamics``,
        ``tolerance``, ...); the best is saved as ``best_model.zip`` in ``save_path`` (by
        default the folder of the training env's ``Monitor`` log, the Zoo's run folder)."""

        def __init__(self, env: dict[str, Any], suites: list[str], episodes: int = 500,
                     seed: int = 12345, every: int = 1000, save_path: str | None = None,
                     verbose: int = 0):  # fmt: skip
            super().__init__(verbose)
            self.env_cfg, self.every, self.save_path = dict(env), int(every), save_path
            self.eval_cfg = {"suites": list(suites), "episodes": int(episodes), "seed": int(seed)}
            self.best, self.next_at, self.suite_eval = -1.0, int(every), None

        def _init_callback(self) -> None:
            self.suite_eval = SuiteEval(self.env_cfg, self.eval_cfg)
            if self.save_path is None:
                try:
                    w = self.training_env.get_attr("results_writer", [0])[0]
                    self.save_path = str(Path(w.file_handler.name).parent)
                except (AttributeError, IndexError):
                    self.save_path = self.logger.get_dir() or "."

        def _evaluate(self) -> None:
            per = self.suite_eval.all(self.model)
            for k, v in per.items():
                self.logger.record(f"eval/success {k}", v["success_rate"])
            score = float(np.mean([v["success_rate"] for v in per.values()]))
            if self.verbose:
                print(f"{self.num_timesteps} steps: " + ", ".join(
                    f"{k} {v['success_rate']:.3f}" for k, v in per.items()))  # fmt: skip
            if score > self.best:
                self.best = score
                self.model.save(Path(self.save_path) / "best_model.zip")

        def _on_step(self) -> bool:
            if self.every > 0 and self.num_timesteps >= self.next_at:
                self.next_at += self.every
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            self._evaluate()

    SuiteCheckpoint.__module__ = _MODULE
    return SuiteCheckpoint


def _buffer(name: str, n_steps: int):
    from truck_env.training.hyperparams import mirrored_buffer

    cls = mirrored_buffer(n_steps)
    cls.__name__ = cls.__qualname__ = name
    cls.__module__ = _MODULE
    return cls


_LAZY = {
    "SuiteCheckpoint": _suite_checkpoint,
    "MirroredReplayBuffer": lambda: _buffer("MirroredReplayBuffer", 1),
    "MirroredNStepReplayBuffer": lambda: _buffer("MirroredNStepReplayBuffer", 2),
}


def __getattr__(name: str):
    # SB3 and torch are imported only when the Zoo asks for one of these classes; each is made
    # once, so pickling a model's buffer class by reference finds the same object.
    if name in _LAZY:
        obj = globals()[name] = _LAZY[name]()
        return obj
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if __name__ == "__main__":
    raise SystemExit(main())
