"""Training configs: the TOML schemas of Stable-Baselines3 and RLlib runs (strict: unknown
keys are errors naming the file and the key) with DAgger's ``[hyperparams]``
(``dagger_hyperparams``, the budget's check), ``read_toml``, and the ``[eval]`` table's suite
and ``evaluate`` arguments. Ray-free and torch-free, so any config can be checked anywhere.
"""

from __future__ import annotations

import copy
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.benchmark.suites import SUITES, make_suite
from truck_env.config import TASK_ARGUMENTS, parse_start
from truck_env.fileio import MAX_DEPTH, check_depth, read_text_bounded

ALGOS = ("PPO", "SAC", "TD3", "DAgger")


#: ``[env]``: the task's arguments (``truck_env.config.TASK_ARGUMENTS``, the options of the
#: core included, so a new one needs nothing here; ``flc_c`` aside) and, for SB3 training,
#: ``num_envs`` and ``start_mix`` (a table { envs = n, start = box } or a list of them; n of
#: the num_envs sub-envs draw their episodes' starts from box, those left over from start).
ENV_KEYS = {"num_envs", *(k for k in TASK_ARGUMENTS if k != "flc_c"), "start_mix"}


# backend: "sb3" (the default) or "rllib" (training.rllib_train's configs); init: an SB3 model zip
# (relative to the config's directory) the run starts from (``training.sb3_train.train``)
TOP_KEYS = {
    "algo", "seed", "total_timesteps", "description", "env", "hyperparams", "eval", "backend",
    "init",
}  # fmt: skip


# suite: one suite name, or suites: a list of "name" or "name:tolerance" (e.g.
# ["hard", "random:strict"]); every suite gets the same episodes and seed.
EVAL_KEYS = {"suite", "suites", "episodes", "seed", "every"}


#: A config larger than this is refused before it is read.
MAX_TOML_BYTES = 4 * 2**20


#: Hyperparameters that are counts (SB3 asserts on them deep inside, or loops forever).
POSITIVE_HYPERPARAMS = ("n_steps", "batch_size", "n_epochs", "buffer_size")


def read_toml(path: str | os.PathLike[str], what: str = "config") -> dict[str, Any]:
    """A TOML file as a dict: ``FileNotFoundError`` if missing, ``ValueError`` naming the file
    (with TOML's line and column) if malformed, nested deeper than ``fileio.MAX_DEPTH``, larger
    than ``MAX_TOML_BYTES`` or not a regular file (``fileio.read_text_bounded``)."""
    p = Path(path)
    text = read_text_bounded(p, what, MAX_TOML_BYTES)
    try:
        return check_depth(tomllib.loads(text), str(p))
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{p}: {e}") from None
    except RecursionError:
        raise ValueError(f"{p}: nested deeper than {MAX_DEPTH} levels") from None


def eval_suite(ev: dict[str, Any]):
    """The fixed suite of a config's ``[eval]`` table (its first, if it names several)."""
    return eval_suites(ev)[0][1]


def eval_suites(ev: dict[str, Any]) -> list[tuple[str, Any, str]]:
    """The ``[eval]`` table's suites as (label, suite, tolerance): ``suites = ["hard",
    "random:strict"]`` or the single ``suite`` (default ``random``, the env's tolerance)."""
    out = []
    for label, name, tol in _suite_names(ev):
        suite = make_suite(
            name, episodes=int(ev.get("episodes", 500)), seed=int(ev.get("seed", 12345))
        )
        out.append((label, suite, tol))
    return out


def suite_labels(ev: dict[str, Any]) -> list[str]:
    """The ``[eval]`` table's suite labels, as ``eval_suites`` names them, without building
    the suites."""
    return [label for label, _, _ in _suite_names(ev)]


def _suite_names(ev: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(label, suite name, tolerance) per ``[eval]`` suite; labels as the reports name them:
    "hard", "random strict"."""
    out = []
    for item in ev.get("suites") or [ev.get("suite", "random")]:
        name, _, tol = str(item).partition(":")
        out.append((name + (" strict" if tol == "strict" else ""), name, tol or ""))
    return out


def eval_kwargs(env_cfg: dict[str, Any]) -> dict[str, Any]:
    """``evaluate`` arguments matching a training env (dynamics, tolerance, step limit)."""
    return {
        "dynamics": (env_cfg.get("dynamics", "paper"),),
        "tolerance": env_cfg.get("tolerance", "standard"),
        "tol_x": env_cfg.get("tol_x"),
        "tol_alpha": env_cfg.get("tol_alpha"),
        "max_steps": int(env_cfg.get("max_episode_steps", 1000)),
        "progress": False,
    }


def load_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads and checks a training config; errors name the file and the key."""
    p = Path(path)
    cfg = read_toml(p)
    if cfg.get("backend") == "rllib":  # training.rllib_train's configs (checked without Ray)
        return load_rllib_config(p)
    unknown = set(cfg) - TOP_KEYS
    if unknown:
        raise ValueError(f"{p}: unknown keys {sorted(unknown)}: allowed {sorted(TOP_KEYS)}")
    algo = cfg.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"{p}: algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    for key in ("seed", "total_timesteps"):
        v = cfg.get(key)
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise ValueError(f"{p}: {key} must be an integer >= 0, got {v!r}")
    env = cfg.setdefault("env", {})
    if set(env) - ENV_KEYS:
        raise ValueError(
            f"{p}: unknown [env] keys {sorted(set(env) - ENV_KEYS)}: allowed {sorted(ENV_KEYS)}"
        )
    if "start_mix" in env:
        check_start_mix(env, str(p), algo)
    ev = cfg.setdefault("eval", {})
    if set(ev) - EVAL_KEYS:
        raise ValueError(
            f"{p}: unknown [eval] keys {sorted(set(ev) - EVAL_KEYS)}: allowed {sorted(EVAL_KEYS)}"
        )
    if "suite" in ev and "suites" in ev:
        raise ValueError(f"{p}: [eval] takes suite or suites, not both")
    suites = ev.get("suites", [])
    if not isinstance(suites, list) or not all(isinstance(x, str) for x in suites):
        raise ValueError(f"{p}: [eval] suites must be a list of strings, got {suites!r}")
    for item in suites:
        name, _, tol = item.partition(":")
        if name not in SUITES or tol not in ("", "standard", "strict"):
            raise ValueError(
                f"{p}: [eval] suites: bad entry {item!r}: allowed a suite of {', '.join(SUITES)}"
                ", optionally followed by :standard or :strict"
            )
    hp = cfg.setdefault("hyperparams", {})
    if not isinstance(hp, dict):
        raise ValueError(f"{p}: [hyperparams] must be a table, got {hp!r}")
    for key in POSITIVE_HYPERPARAMS:
        v = hp.get(key)
        if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 1):
            raise ValueError(f"{p}: hyperparams.{key} must be an integer >= 1, got {v!r}")
    if "init" in cfg:
        cfg["init"] = check_init(cfg["init"], p, algo)
    if algo == "DAgger":
        if cfg["env"].get("action_mode", "setpoint") not in ("steer", "setpoint"):
            raise ValueError(f"{p}: DAgger distils the planner: [env] action_mode 'steer' or "
                             f"'setpoint', got {cfg['env']['action_mode']!r}")  # fmt: skip
        check_budget(cfg["total_timesteps"], dagger_hyperparams(cfg["hyperparams"], str(p)), str(p))
    cfg["name"] = p.stem
    return cfg


def check_init(init: Any, p: Path, algo: str) -> str:
    """``init``: the path (absolute, or relative to the config's directory) of an existing SB3
    model zip; returned resolved. SB3 algorithms only."""
    if algo == "DAgger":
        raise ValueError(f"{p}: init is for the SB3 algorithms, not DAgger")
    if not isinstance(init, str) or not init.endswith(".zip"):
        raise ValueError(f"{p}: init must be the path of an SB3 model .zip, got {init!r}")
    path = (p.parent / init).resolve()
    if not path.is_file():
        raise ValueError(f"{p}: init: model not found: {path}")
    return str(path)


def check_start_mix(env: dict[str, Any], p: str, algo: str) -> tuple[list[dict[str, Any]], int]:
    """``[env] start_mix``: a table ``{ envs = n, start = box }`` or a list of them, leaving at
    least one of ``num_envs`` sub-envs (``TruckTrailerVecEnv``'s default, 1, if not given) to
    ``start``; SB3 algorithms only. Returns the entries as a list and the sub-envs left."""
    mix = env["start_mix"]
    if algo == "DAgger":
        raise ValueError(f"{p}: [env] start_mix is for the SB3 algorithms, not DAgger")
    items = [mix] if isinstance(mix, dict) else mix
    if not isinstance(items, list) or not items:
        raise ValueError(f"{p}: [env] start_mix must be a table or a list of tables")
    for m in items:
        if not isinstance(m, dict) or set(m) != {"envs", "start"}:
            raise ValueError(f"{p}: [env] start_mix entries take envs and start, got {m!r}")
        n = m["envs"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ValueError(f"{p}: [env] start_mix envs must be an integer >= 1, got {n!r}")
        parse_start(m["start"], name="start_mix.start")
    taken = sum(m["envs"] for m in items)
    left = int(env.get("num_envs", 1)) - taken
    if left < 1:
        raise ValueError(f"{p}: [env] start_mix takes {taken} sub-envs, "
                         f"num_envs must leave start at least one")  # fmt: skip
    return list(items), left


# DAgger's [hyperparams] (``training.distill``), checked by ``load_config``.

#: DAgger's hyperparameters and their defaults.
DAGGER_DEFAULTS: dict[str, Any] = {
    "iterations": 4,  # behaviour cloning, then 3 DAgger iterations
    "bc_timesteps": 256_000,
    "dagger_timesteps": 64_000,  # per DAgger iteration
    "random_fraction": 0.25,  # of num_envs, from the default start box
    "label_frac": 0.125,  # rows the planner labels per student step
    "fit_steps": 3000,  # Adam steps per refit
    "batch_size": 512,
    "dagger_weight": 0.5,  # the share of each minibatch drawn from the DAgger pairs
    "learning_rate": 1e-3,  # decays linearly to a tenth within each refit
    "log_std": -3.0,
    "planner_budget": 20000,  # the planner's CEM rollouts per search
    "coach": False,  # DAgger labels: the docking law nearest the student's action
    "coach_margin": 0.0,  # coached laws must dock with at least this margin
    "policy_kwargs": {"net_arch": [64, 64]},
    "finetune_timesteps": 0,  # PPO after DAgger (0: none)
    "finetune_envs": 16,
    "finetune_log_std": -2.5,
    "finetune": {
        "n_steps": 256,
        "batch_size": 1024,
        "n_epochs": 10,
        "gamma": 0.995,
        "gae_lambda": 0.95,
        "clip_range": 0.1,
        "learning_rate": "lin_1e-4",
    },
}
#: The budget's parts, in env steps.
DAGGER_BUDGET = ("bc_timesteps", "dagger_timesteps", "finetune_timesteps")


def dagger_hyperparams(hp: dict[str, Any], where: str = "config") -> dict[str, Any]:
    """``[hyperparams]`` of a DAgger config with the defaults filled in; unknown keys and bad
    values are ``ValueError`` naming the key."""
    unknown = set(hp) - set(DAGGER_DEFAULTS)
    if unknown:
        raise ValueError(
            f"{where}: unknown DAgger [hyperparams] {sorted(unknown)}: "
            f"allowed {sorted(DAGGER_DEFAULTS)}"
        )
    if not isinstance(hp.get("finetune", {}), dict):
        raise ValueError(f"{where}: [hyperparams] finetune must be a table of PPO arguments")
    out = copy.deepcopy(DAGGER_DEFAULTS)
    ft = {**out["finetune"], **copy.deepcopy(hp.get("finetune", {}))}
    out.update(copy.deepcopy(hp))
    out["finetune"] = ft
    ints = ("iterations", "fit_steps", "batch_size", "planner_budget", "bc_timesteps",
            "finetune_envs")  # fmt: skip
    for k in ints:
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{where}: [hyperparams] {k} must be an integer >= 1, got {v!r}")
    for k in ("dagger_timesteps", "finetune_timesteps"):
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"{where}: [hyperparams] {k} must be an integer >= 0, got {v!r}")
    for k in ("random_fraction", "label_frac", "dagger_weight", "coach_margin"):
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
            raise ValueError(f"{where}: [hyperparams] {k} must be a number in [0, 1], got {v!r}")
    for k in ("learning_rate", "log_std", "finetune_log_std"):
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise ValueError(f"{where}: [hyperparams] {k} must be a finite number, got {v!r}")
    if not isinstance(out["coach"], bool):
        v = out["coach"]
        raise ValueError(f"{where}: [hyperparams] coach must be true or false, got {v!r}")
    if out["learning_rate"] <= 0:
        raise ValueError(f"{where}: [hyperparams] learning_rate must be > 0")
    if not isinstance(out["policy_kwargs"], dict):
        raise ValueError(f"{where}: [hyperparams] policy_kwargs must be a table")
    return out


def budget_of(hp: dict[str, Any]) -> int:
    """The env steps a run takes: behaviour cloning, the DAgger iterations, the fine-tune."""
    dagger = (hp["iterations"] - 1) * hp["dagger_timesteps"]
    return hp["bc_timesteps"] + dagger + hp["finetune_timesteps"]


def check_budget(total: int, hp: dict[str, Any], where: str = "config") -> None:
    """``total_timesteps`` must be the sum of the parts (so the table's budget column is
    what a run takes)."""
    if total != budget_of(hp):
        raise ValueError(
            f"{where}: total_timesteps = {total} but bc_timesteps + (iterations - 1) x "
            f"dagger_timesteps + finetune_timesteps = {budget_of(hp)}"
        )


RLLIB_KEYS = {
    "backend", "algo", "seed", "total_timesteps", "iterations", "description", "env",
    "env_runners", "training", "model", "eval",
}  # fmt: skip


RLLIB_EVAL_KEYS = {"suite", "episodes", "seed"}


RLLIB_ALGOS = ("PPO",)


def _check_keys(p: str, where: str, got: dict, allowed: set) -> None:
    unknown = set(got) - allowed
    if unknown:
        raise ValueError(f"{p}: unknown {where} keys {sorted(unknown)}: allowed {sorted(allowed)}")


def load_rllib_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads and checks an RLlib training config (``backend = "rllib"``; see
    ``truck_env.training.rllib_train``)."""
    p = Path(path)
    cfg = read_toml(p)
    _check_keys(str(p), "top-level", cfg, RLLIB_KEYS)
    if cfg.get("backend", "rllib") != "rllib":
        raise ValueError(f"{p}: backend must be 'rllib', got {cfg['backend']!r}")
    if cfg.get("algo") not in RLLIB_ALGOS:
        raise ValueError(
            f"{p}: algo must be one of {', '.join(RLLIB_ALGOS)}, got {cfg.get('algo')!r}"
        )
    for key in ("seed", "total_timesteps", "iterations"):
        v = cfg.get(key, 0)
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise ValueError(f"{p}: {key} must be an integer >= 0, got {v!r}")
    if not cfg.get("total_timesteps") and not cfg.get("iterations"):
        raise ValueError(f"{p}: set total_timesteps or iterations")
    for section in ("env", "env_runners", "training", "model", "eval"):
        cfg.setdefault(section, {})
    _check_keys(str(p), "[env]", cfg["env"], ENV_KEYS - {"num_envs", "start_mix"})
    _check_keys(str(p), "[eval]", cfg["eval"], RLLIB_EVAL_KEYS)
    cfg["name"] = p.stem
    return cfg
