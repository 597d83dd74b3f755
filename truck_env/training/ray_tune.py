"""A Ray Tune search over seeds and hyperparameters of a training config (``truck-env sweep``).

Needs the ``ray`` extra (``pip install 'truck-env[ray]'``); Ray is imported only when a
sweep runs. A sweep config (``baselines/sweeps/``)::

    base = "baselines/configs/ppo_setpoint_paper.toml"   # an SB3 or an RLlib training config
    total_timesteps = 200_000     # overrides the base's budget (optional)
    num_samples = 1               # samples of the search space (grids: each grid point)
    metric = "success_rate"       # success_rate (max) or docking_error_mean (min)
    cpus_per_trial = 1

    [search]                      # dotted keys into the base config
    seed = [0, 1, 2]                                    # a list: grid search
    "hyperparams.learning_rate" = { loguniform = [1e-4, 1e-3] }
    "hyperparams.n_epochs" = { choice = [5, 10] }
    "hyperparams.gamma" = 0.99                          # a constant

    [eval]                        # the fixed suite every trial is evaluated on
    suite = "random"
    episodes = 500
    seed = 12345

Search values: a list or ``{grid = [...]}`` (grid search), ``{choice = [...]}``,
``{uniform = [lo, hi]}``, ``{loguniform = [lo, hi]}``, ``{randint = [lo, hi]}``, or a constant.
Keys: ``seed``, ``total_timesteps``, ``iterations`` (RLlib) and ``section.key`` (SB3:
``hyperparams``, ``env``; RLlib: ``training``, ``env``, ``env_runners``, ``model``).

Each trial (a Tune function trainable, ``cpus_per_trial`` CPUs; an RLlib trial also gets a
CPU per env runner) trains with ``training.sb3_train.train`` (SB3, backend ``sb3``) or
``training.rllib_train.train_rllib`` (``backend = "rllib"`` in the base config), then evaluates the
final model with ``benchmark.evaluate`` on the fixed suite under the base config's
dynamics and tolerance. The driver evaluates the fuzzy baseline on the same cases and writes
into ``<out>/<name>/`` (``--out``, default ``runs/sweeps``; ``name`` defaults to the sweep
file's stem): Tune's experiment state and trial directories (each trial's model in
``<trial>/run/``), and the table: ``results.csv`` and ``results.json`` (one row per trial:
its parameters, success rate and Wilson interval, docking error, steps, wall time, status)
and ``results.md`` (the same rows, then the eval report's Markdown table with the fuzzy
baseline and every trial, compared to it with McNemar's test). ``results.json`` also holds
that report (``truck-env/eval/1``).

``--address`` joins a running cluster (``auto``, or ``ray://head:10001``); by default a local
Ray with the machine's CPUs. ``--resume`` continues an interrupted sweep from
``<out>/<name>`` (``Tuner.restore``: finished trials are kept, unfinished and errored ones
run again from the start).
"""

from __future__ import annotations

import copy
import csv
import functools
import json
import os
import time
from pathlib import Path
from typing import Any

from truck_env.benchmark.resolve import resolve_policies
from truck_env.benchmark.runner import SCHEMA, evaluate
from truck_env.benchmark.stats import compare
from truck_env.reporting.report import format_markdown, public_report
from truck_env.training.schema import eval_kwargs, eval_suite, load_rllib_config, read_toml
from truck_env.training.schema import load_config as load_sb3_config

__all__ = ["load_sweep", "run_sweep", "write_table"]

SWEEP_KEYS = {
    "base", "name", "description", "total_timesteps", "iterations", "num_samples", "metric",
    "mode", "cpus_per_trial", "max_concurrent_trials", "search", "eval",
}  # fmt: skip
METRICS = {"success_rate": "max", "docking_error_mean": "min"}
SPACE_KINDS = ("grid", "choice", "uniform", "loguniform", "randint")


def _base_backend(path: Path) -> str:
    return read_toml(path).get("backend", "sb3")


def load_sweep(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads and checks a sweep config; loads its base training config."""
    p = Path(path)
    sw = read_toml(p, "sweep config")
    unknown = set(sw) - SWEEP_KEYS
    if unknown:
        raise ValueError(f"{p}: unknown keys {sorted(unknown)}: allowed {sorted(SWEEP_KEYS)}")
    if "base" not in sw:
        raise ValueError(f"{p}: base (a training config path) is required")
    base = Path(sw["base"])
    if not base.is_absolute() and not base.is_file() and (p.parent / base).is_file():
        base = p.parent / base
    if not base.is_file():
        raise FileNotFoundError(f"{p}: base config not found: {sw['base']}")
    backend = _base_backend(base)
    if backend == "rllib":
        load_config = load_rllib_config
    elif backend == "sb3":
        load_config = load_sb3_config
    else:
        raise ValueError(f"{base}: backend must be 'sb3' or 'rllib', got {backend!r}")
    sw["backend"] = backend
    sw["base_config"] = load_config(base)
    sw["base"] = str(base.resolve())
    sw.setdefault("name", p.stem)
    sw.setdefault("num_samples", 1)
    metric = sw.setdefault("metric", "success_rate")
    if metric not in METRICS:
        raise ValueError(f"{p}: metric must be one of {', '.join(METRICS)}, got {metric!r}")
    sw.setdefault("mode", METRICS[metric])
    sw.setdefault("cpus_per_trial", 1)
    sw.setdefault("max_concurrent_trials", 0)
    sw.setdefault("search", {})
    ev = sw.get("eval") or {
        k: v for k, v in sw["base_config"].get("eval", {}).items() if k != "every"
    }
    sw["eval"] = ev
    if set(ev) - {"suite", "episodes", "seed"}:
        raise ValueError(
            f"{p}: unknown [eval] keys {sorted(set(ev) - {'suite', 'episodes', 'seed'})}"
        )
    for key, spec in sw["search"].items():
        _space(key, spec, str(p))  # checks; Tune objects are built on the driver later
    return sw


def _space(key: str, spec: Any, where: str = "sweep"):
    from ray import tune

    if isinstance(spec, list):
        return tune.grid_search(spec)
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in SPACE_KINDS:
            raise ValueError(
                f"{where}: [search] {key}: expected one of {', '.join(SPACE_KINDS)}, got {spec}"
            )
        kind, v = next(iter(spec.items()))
        if kind == "grid":
            return tune.grid_search(list(v))
        if kind == "choice":
            return tune.choice(list(v))
        if not isinstance(v, list) or len(v) != 2:
            raise ValueError(f"{where}: [search] {key}: {kind} needs [lo, hi], got {v!r}")
        return getattr(tune, kind)(*v)
    return spec


def _apply(cfg: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    cfg = copy.deepcopy(cfg)
    for key, value in params.items():
        *parents, leaf = key.split(".")
        d = cfg
        for part in parents:
            d = d.setdefault(part, {})
        d[leaf] = value
    return cfg


def _label(params: dict[str, Any]) -> str:
    def short(v):
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    return " ".join(f"{k.split('.')[-1]}={short(v)}" for k, v in sorted(params.items()))


def _trial(params: dict[str, Any], *, sweep: dict[str, Any]) -> None:
    """One Tune trial: train the configuration, evaluate it on the fixed suite, report."""
    from ray import tune

    cfg = _apply(sweep["base_config"], params)
    for key in ("total_timesteps", "iterations"):
        if key in sweep and key not in params:
            cfg[key] = sweep[key]
    run_dir = Path(tune.get_context().get_trial_dir()) / "run"
    t0 = time.perf_counter()
    mode = cfg["env"].get("action_mode", "steer")
    if sweep["backend"] == "rllib":
        from truck_env.training.rllib_train import load_policy, train_rllib

        summary = train_rllib(cfg, out=run_dir, evaluate_at_end=False)
        policy = load_policy(summary["checkpoint"], mode)
    else:
        from truck_env.training.sb3_train import train

        cfg["eval"] = {}  # no periodic evaluation inside: the sweep's suite is the judge
        summary = train(cfg, out=run_dir)
        policy = resolve_policies([], models=[summary["model"]], algo=cfg["algo"], mode=mode)[0]
    varying = {k: v for k, v in params.items() if isinstance(sweep["search"].get(k), list | dict)}
    policy.name = _label(varying) or "trial"
    report = evaluate([policy], eval_suite(sweep["eval"]), **eval_kwargs(cfg["env"]))
    entry = public_report(report)["policies"][0]
    m = entry["metrics"]
    tune.report({
        "success_rate": m["success_rate"],
        "success_ci_low": m["success_ci95"][0],
        "success_ci_high": m["success_ci95"][1],
        "docking_error_mean": m["docking_error_mean"],
        "timesteps": int(summary["total_timesteps"]),
        "train_wall_s": round(time.perf_counter() - t0, 2),
        "eval_entry": json.dumps(entry),
    })  # fmt: skip


def _resources(sweep: dict[str, Any]):
    from ray import tune

    cpus = float(sweep["cpus_per_trial"])
    if sweep["backend"] == "rllib":
        runners = int(sweep["base_config"]["env_runners"].get("num_env_runners", 0) or 0)
        return tune.PlacementGroupFactory([{"CPU": cpus}] + [{"CPU": 1.0}] * runners)
    return {"cpu": cpus}


def run_sweep(
    sweep: dict[str, Any],
    *,
    out: str | os.PathLike[str] = "runs/sweeps",
    address: str | None = None,
    resume: bool = False,
    verbose: int = 0,
) -> dict[str, Any]:
    """Runs (or, with ``resume``, continues) a loaded sweep; writes and returns the table."""
    from ray import tune

    from truck_env.integrations.rllib_env import ensure_ray

    ensure_ray(address)
    storage = Path(out).resolve()
    exp_dir = storage / sweep["name"]
    trainable = tune.with_resources(functools.partial(_trial, sweep=sweep), _resources(sweep))
    if resume:
        if not tune.Tuner.can_restore(str(exp_dir)):
            raise FileNotFoundError(f"no sweep to resume in {exp_dir}")
        tuner = tune.Tuner.restore(
            str(exp_dir), trainable, resume_unfinished=True, restart_errored=True
        )
    else:
        space = {k: _space(k, v) for k, v in sweep["search"].items()}
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(
                metric=sweep["metric"],
                mode=sweep["mode"],
                num_samples=int(sweep["num_samples"]),
                max_concurrent_trials=int(sweep["max_concurrent_trials"]) or None,
            ),
            run_config=tune.RunConfig(
                name=sweep["name"], storage_path=str(storage), verbose=verbose
            ),
        )
    grid = tuner.fit()
    return write_table(sweep, grid, exp_dir)


def write_table(sweep: dict[str, Any], grid, exp_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Gathers the trials of a ``ResultGrid`` into ``results.{csv,json,md}`` in ``exp_dir``."""
    exp_dir = Path(exp_dir)
    rows, entries = [], []
    for r in grid:
        params = dict(r.config or {})
        m = r.metrics or {}
        trial = Path(r.path).name.removeprefix("_trial_") if r.path else ""
        status = "error" if r.error else "ok" if m.get("success_rate") is not None else "unfinished"
        row: dict[str, Any] = {"trial": trial, "status": status}
        row.update({k: params.get(k) for k in sorted(sweep["search"])})
        for k in ("success_rate", "success_ci_low", "success_ci_high", "docking_error_mean",
                  "timesteps", "train_wall_s"):  # fmt: skip
            row[k] = m.get(k)
        rows.append(row)
        if status == "ok" and m.get("eval_entry"):
            entries.append(json.loads(m["eval_entry"]))
    rows.sort(key=lambda r: r["trial"])
    entries.sort(key=lambda e: e["name"])
    env_cfg = sweep["base_config"]["env"]
    suite = eval_suite(sweep["eval"])
    base = evaluate(resolve_policies(["fuzzy"]), suite, **eval_kwargs(env_cfg))
    fuzzy = base["policies"][0]
    report = dict(base)
    report["policies"] = [fuzzy, *entries]
    report["comparisons"] = [compare(fuzzy, e) for e in entries]
    assert report["schema"] == SCHEMA
    exp_dir.mkdir(parents=True, exist_ok=True)
    fields = list(rows[0]) if rows else ["trial", "status"]
    with open(exp_dir / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    key = sweep["metric"]
    ok = [r for r in rows if r.get(key) is not None]
    best = (max if sweep["mode"] == "max" else min)(ok, key=lambda r: r[key]) if ok else None
    table = {
        "schema": "truck-env/sweep/1",
        "name": sweep["name"],
        "base": sweep["base"],
        "backend": sweep["backend"],
        "metric": key,
        "mode": sweep["mode"],
        "search": sweep["search"],
        "trials": rows,
        "best": best,
        "fuzzy_success_rate": fuzzy["metrics"]["success_rate"],
        "report": report,
    }
    (exp_dir / "results.json").write_text(json.dumps(table, indent=1) + "\n")
    md = [f"# truck-env sweep: {sweep['name']}", "", f"base `{sweep['base']}` ({sweep['backend']})"]
    md += ["", "| " + " | ".join(fields) + " |", "|" + "|".join("---" for _ in fields) + "|"]
    md += ["| " + " | ".join(_cell(r[f]) for f in fields) + " |" for r in rows]
    md += ["", format_markdown(report).replace("## truck-env eval", "## eval", 1)]
    (exp_dir / "results.md").write_text("\n".join(md))
    return table


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
