"""An Optuna search over a training config's hyperparameters, scored on the validation suites.

    python baselines/tune.py baselines/sweeps/optuna_ppo_steer_paper.toml --trials 12
    python baselines/tune.py baselines/sweeps/optuna_ppo_steer_paper.toml --report-only

The search file is a sweep config (``baselines/sweeps/``, the format of ``truck-env sweep``):
``base`` (the training config), ``total_timesteps`` (each trial's budget) and ``[search]``
(dotted keys into the base config: ``{choice = [...]}``, ``{uniform = [lo, hi]}``,
``{loguniform = [lo, hi]}``, ``{randint = [lo, hi]}`` (hi excluded), or a constant). Each trial
trains with ``training.sb3_train.train`` (the base config's seed, its training-time evaluation and
best-checkpoint rule), then scores the run's agent on the validation suites of
``run_results.py`` (``val hard`` and ``val random strict``, seed 777, 1000 cases each): the
mean success, maximised by Optuna's TPE sampler (seed 0). No reported suite is looked at.

Resumable: the study lives in ``<out>/<name>.journal`` (Optuna's journal storage; ``--out``,
default ``runs/tune``), and a rerun adds trials to it. ``--report-only`` prints the trials.
Needs ``optuna`` (the ``zoo`` extra).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

KINDS = ("choice", "uniform", "loguniform", "randint")


def load_search(path: Path) -> dict:
    from truck_env.training.schema import load_config, read_toml

    s = read_toml(path, "search")
    unknown = set(s) - {"base", "total_timesteps", "search", "description"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
    base = load_config((path.parent / s["base"]).resolve())
    for key, v in s.get("search", {}).items():
        section, _, name = key.partition(".")
        if section not in ("env", "hyperparams") or not name:
            raise ValueError(f"{path}: search key {key!r}: allowed env.<key> or hyperparams.<key>")
        if isinstance(v, dict) and (len(v) != 1 or next(iter(v)) not in KINDS):
            raise ValueError(f"{path}: search {key}: one of {', '.join(KINDS)}, got {v!r}")
    return {"base": base, "steps": int(s.get("total_timesteps", base["total_timesteps"])),
            "search": s.get("search", {}), "name": path.stem}  # fmt: skip


def suggest(trial, key: str, v):
    if not isinstance(v, dict):
        return v
    kind, arg = next(iter(v.items()))
    if kind == "choice":
        return trial.suggest_categorical(key, arg)
    if kind == "uniform":
        return trial.suggest_float(key, arg[0], arg[1])
    if kind == "loguniform":
        return trial.suggest_float(key, arg[0], arg[1], log=True)
    return trial.suggest_int(key, arg[0], arg[1] - 1)


def objective(spec: dict, out: Path):
    import torch
    from run_results import VALIDATION, _evaluate

    from truck_env.benchmark import load_sb3
    from truck_env.training.sb3_train import train

    torch.set_num_threads(1)

    def run(trial) -> float:
        cfg = copy.deepcopy(spec["base"])
        for key, v in spec["search"].items():
            section, _, name = key.partition(".")
            cfg[section][name] = suggest(trial, key, v)
        t0 = time.perf_counter()
        s = train(cfg, total_timesteps=spec["steps"], out=out / spec["name"] / f"t{trial.number}")
        best = Path(s["model"]).with_name("best_model.zip")
        model = best if best.is_file() else Path(s["model"])
        env = cfg["env"]
        pol = load_sb3(str(model), cfg["algo"], env["action_mode"])
        val = {k: m["success_rate"] for k, m in
               _evaluate(pol, env.get("dynamics", "paper"), VALIDATION).items()}  # fmt: skip
        for k, x in val.items():
            trial.set_user_attr(k, x)
        trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 1))
        return sum(val.values()) / len(val)

    return run


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("search", type=Path)
    p.add_argument("--trials", type=int, default=10, help="trials to add")
    p.add_argument("--timeout", type=float, help="seconds: start no trial after this")
    p.add_argument("--out", type=Path, default=Path("runs/tune"))
    p.add_argument("--report-only", action="store_true")
    args = p.parse_args(argv)
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    spec = load_search(args.search)
    args.out.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(args.out / f"{spec['name']}.journal")))
    study = optuna.create_study(study_name=spec["name"], storage=storage, direction="maximize",
                                sampler=optuna.samplers.TPESampler(seed=0),
                                load_if_exists=True)  # fmt: skip
    if not args.report_only:
        study.optimize(objective(spec, args.out), n_trials=args.trials, timeout=args.timeout)
    rows = [{"trial": t.number, "state": t.state.name, "score": t.value, **t.params,
             **t.user_attrs} for t in study.trials]  # fmt: skip
    print(json.dumps(rows, indent=1))
    done = [t for t in study.trials if t.value is not None]
    if done:
        b = study.best_trial
        print(f"best: trial {b.number}, score {b.value:.4f}, {b.params}, {b.user_attrs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
