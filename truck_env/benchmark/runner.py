"""Runs policies over a suite of initial states: the episode records and the report.

```python
from truck_env.benchmark import evaluate, make_suite, resolve_policies
from truck_env.reporting import format_table

report = evaluate(resolve_policies(["fuzzy", "flc-t"]), make_suite("grid"))
print(format_table(report))
```

or ``truck-env eval --policy fuzzy --policy flc-t --suite grid`` (see ``truck-env eval -h``).

## Running

Each (policy, dynamics) pair runs every case of the suite once, all cases at once:
``truck_env.vector.TruckTrailerVectorEnv`` with ``reset(options={"state": cases})`` (one
call into Rust per step for the whole batch), the policy called on the stacked ``(n, 4)``
observations. Episodes that ended are ignored from then on (the vector env autoresets them;
their later steps are discarded). ``backend="single"`` steps a list
of ``TruckTrailerEnv`` in lock-step instead, dropping ended episodes from the batch.

A policy that carries a Rust-side controller (``Policy.rust``: the fuzzy cascade, FLC_T
alone, FLL controllers) runs **fused** under ``backend="auto"`` (or ``"fused"``): the same
batch, stepped the same way, but the whole loop (the policy's actions, the steps, the path
lengths and trajectories) runs in Rust with the GIL released (``FLCTPolicy.run_episodes``,
``truck_core::batch::run_episodes``), and the records are the per-step path's, bit for bit
(``tests/test_evaluate.py`` checks it). ``backend="vector"`` keeps the per-step loop for
every policy; the report's ``config.backend`` is ``"vector"`` for both.

## Perturbations (the robustness suites)

``run_episodes`` and ``evaluate`` run one task, a ``truck_env.config.TaskSpec`` (``task``) or
the one their keyword arguments make (``task_of``: the env's arguments, ``max_steps`` for
``max_episode_steps``), handed to the envs as it is in every backend: among them ``params``
(the rig, ``Params`` or a mapping with ``v``, ``cab_length``, ``trailer_length``),
``obs_noise`` (Gaussian sigmas on the observed state, ``TruckTrailerEnv``'s forms) and
``steer_rate`` (degrees per step). The noise is per case:
case ``i`` (its index in the suite; ``case_offset`` shifts it for a shard) runs in an env whose
core is seeded with ``truck_env.vector.core_seed(noise_seed + i)``, as
``TruckTrailerEnv().reset(seed=noise_seed + i)`` seeds it, so its noise, and its record, do not
depend on the batch, its size, its order, its threads or the backend (fused, vector, single).
The report's ``config`` names the perturbations in force (``params``, then every option set,
in name order, such as ``obs_noise`` with its ``noise_seed`` and ``steer_rate``; keys absent
when not set: ``perturbations``).

## Episode record (one per case)

``case`` (index), ``start`` ``[x, y, alpha, beta]``, ``outcome`` (docked, missed, jackknifed,
out_of_bounds, truncated), ``steps``, ``final`` ``[x, y, alpha, beta]`` (the env's ``info``
at the end: for docked and missed, the crossing of the dock line), ``path_length`` (sum of the
trailer rear's step distances, ``sqrt(dx^2 + dy^2)``), ``path_ratio`` (``path_length /
hypot(x0, y0)``: path length over the straight-line distance from the start to the dock,
Kong and Kosko's "trajectory error"), ``docking_error``.

**Docking error** is Kong and Kosko's (1992, "Adaptive fuzzy systems for backing up a
truck-and-trailer"; Kosko, *Neural Networks and Fuzzy Systems*, ch. 9): the Euclidean distance
from the final (x, y, angle) to the target, lengths in the paper's units and the angle in
degrees. Our target is the dock, ``(0, 0, 0)``: ``sqrt(x_f**2 + y_f**2 + alpha_f**2)``. At the
dock line ``y_f = 0``, so for docked and missed episodes it is ``hypot(x_f, alpha_f)``; other
endings keep their distance to the dock. (Quoted from memory of those sources, not checked
against them here.)

## JSON report (``schema: "truck-env/eval/1"``)

```
{"schema": "truck-env/eval/1",
 "suite": {"name", "version", "params", "n", "cases": [[x, y, alpha, beta], ...]},
 "config": {"dynamics": [...], "tolerance", "tol_x", "tol_alpha", "max_steps", "backend",
            "truck_env_version"},
 "policies": [{"name", "kind", "mode", "dynamics", "source", "metrics": {...},
               "episodes": [{...episode record...}, ...]}, ...],
 "comparisons": [{"dynamics", "baseline", "policy", "n", "success_diff",
                  "mcnemar": {"b", "c", "p"}, "z_test": {"z", "p"}, "significant"}, ...]}
```
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from truck_env import _core
from truck_env._core import __version__
from truck_env.benchmark.resolve import Policy
from truck_env.benchmark.stats import compare, summarize
from truck_env.benchmark.suites import Suite, gc_paused
from truck_env.config import OUTCOMES, TaskSpec
from truck_env.env import TruckTrailerEnv
from truck_env.vector import TruckTrailerVectorEnv, core_seeds

#: The JSON report's format (``"schema"``), as ``evaluate`` builds it; the reporting and the
#: gates read it.
SCHEMA = "truck-env/eval/1"

_CODE = {name: code for code, name in enumerate(OUTCOMES)}

#: ``run_episodes``'s backends: ``auto`` (fused for a policy with a Rust-side controller, else
#: vector), ``fused`` (whole episodes in Rust), ``vector`` (one vector-env step per call),
#: ``single`` (a list of single envs).
BACKENDS = ("auto", "fused", "vector", "single")


def policy_actions(policy: Policy, obs: np.ndarray) -> np.ndarray:
    m = len(obs)
    try:
        a = np.asarray(policy.act(obs), dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"policy {policy.name!r} failed on observations ({m}, 4): {e}") from e
    if a.shape == (m,):
        a = a.reshape(m, 1)
    if a.shape != (m, 1):
        raise ValueError(
            f"policy {policy.name!r} returned actions of shape {a.shape}, expected ({m}, 1)"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"policy {policy.name!r} returned non-finite actions")
    return a


def _progress(total: int, desc: str, show: bool | None):
    if show is None:
        show = sys.stderr.isatty()
    if not show:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, unit="ep")


def _records(cases, codes, steps, final, path_length) -> list[dict[str, Any]]:
    """The episode records of every runner, built in Rust (``_core.episode_records``): the
    start's straight distance comes from ``math.hypot`` here, as the records always had it."""
    cases = np.ascontiguousarray(cases, dtype=np.float64)
    straight = np.fromiter(
        map(math.hypot, cases[:, 0].tolist(), cases[:, 1].tolist()), np.float64, len(cases)
    )
    # The records hold no reference cycles: the cyclic collector, which would otherwise run
    # over every new dict many times, is paused while they are made (half the time).
    with gc_paused():
        return _core.episode_records(
            cases,
            np.ascontiguousarray(codes, dtype=np.uint8),
            np.ascontiguousarray(steps, dtype=np.int64),
            np.ascontiguousarray(final, dtype=np.float64),
            np.ascontiguousarray(path_length, dtype=np.float64),
            straight,
        )


def task_of(task: TaskSpec | None = None, /, max_steps: Any = None, **kwargs: Any) -> TaskSpec:
    """The runners' task: ``task`` (a ``TaskSpec``) with the keyword arguments given replaced
    (``TaskSpec.of``'s, ``max_steps`` the step limit ``max_episode_steps``)."""
    if max_steps is not None:
        kwargs["max_episode_steps"] = max_steps
    return TaskSpec.of(task, **kwargs)


def run_episodes(
    policy: Policy,
    cases: np.ndarray,
    task: TaskSpec | None = None,
    *,
    record_paths: bool = False,
    progress: bool | None = None,
    backend: str = "auto",
    noise_seed: int = 0,
    case_offset: int = 0,
    **task_kwargs: Any,
) -> tuple[list[dict[str, Any]], list[np.ndarray] | None]:
    """Runs ``policy`` once from every case; returns the episode records (in case order) and,
    with ``record_paths``, each episode's rear trajectory as an ``(steps + 1, 2)`` array.
    The task is ``task`` or the one ``task_kwargs`` make (``task_of``: ``dynamics``,
    ``tolerance``, ``tol_x``, ``tol_alpha``, ``max_steps``, the perturbations ``params``,
    ``obs_noise``, ``steer_rate``, see the module's Perturbations), in the policy's action
    mode and with its env arguments (``Policy.env_kwargs``); case ``i``'s core seed is
    ``core_seed(noise_seed + case_offset + i)``."""
    cases = np.ascontiguousarray(np.asarray(cases, dtype=np.float64).reshape(-1, 4))
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: allowed {', '.join(BACKENDS)}")
    if backend == "fused" and policy.rust is None:
        raise ValueError(
            f"backend 'fused' needs a policy with a Rust-side controller; {policy.name!r} acts "
            "from Python (use auto or vector)"
        )
    fused = backend in ("auto", "fused") and policy.rust is not None
    use_vector = backend in ("auto", "vector")
    spec = task_of(task, **task_kwargs, action_mode=policy.mode, **policy.env_kwargs)
    for name, value in (("noise_seed", noise_seed), ("case_offset", case_offset)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ValueError(f"invalid {name} = {value!r}: allowed an integer >= 0")
    seeds = list(
        range(int(noise_seed) + int(case_offset), int(noise_seed) + int(case_offset) + len(cases))
    )
    bar = _progress(len(cases), f"{policy.name} ({spec.dynamics})", progress)
    try:
        if fused:
            return _run_fused(policy, cases, spec, record_paths, bar, seeds)
        if use_vector:
            return _run_vector(policy, cases, spec, record_paths, bar, seeds)
        return _run_single(policy, cases, spec, record_paths, bar, seeds)
    finally:
        if bar is not None:
            bar.close()


def _run_vector(policy, cases, task, record_paths, bar, seeds):
    n = len(cases)
    env = TruckTrailerVectorEnv(n, task)
    obs, info = env.reset(seed=seeds, options={"state": cases})
    x, y = info["x"].copy(), info["y"].copy()
    done = np.zeros(n, dtype=bool)
    outcome = np.empty(n, dtype=object)
    steps = np.zeros(n, dtype=np.int64)
    final = np.zeros((n, 4), dtype=np.float64)
    path = np.zeros(n, dtype=np.float64)
    traj = [np.column_stack([x, y])] if record_paths else None
    while not done.all():
        live = ~done
        # Only running episodes are asked for actions; ended ones (autoreset by the vector
        # env, their steps discarded) get 0.
        actions = np.zeros((n, 1), dtype=np.float64)
        actions[live] = policy_actions(policy, obs[live])
        obs, _, term, trunc, inf = env.step(actions)
        nx, ny = inf["x"], inf["y"]
        dx, dy = nx - x, ny - y  # sqrt(dx^2 + dy^2), as every runner: the same bits
        path[live] += np.sqrt(dx * dx + dy * dy)[live]
        x, y = nx.copy(), ny.copy()
        if traj is not None:
            traj.append(np.column_stack([x, y]))
        new = (term | trunc) & live
        if new.any():
            outcome[new] = inf["outcome"][new]
            steps[new] = inf["steps"][new]
            final[new] = np.column_stack([inf["x"], inf["y"], inf["alpha"], inf["beta"]])[new]
            done |= new
            if bar is not None:
                bar.update(int(new.sum()))
    env.close()
    codes = np.array([_CODE[o] for o in outcome.tolist()], dtype=np.uint8)
    records = _records(cases, codes, steps, final, path)
    paths = None
    if traj is not None:
        t = np.stack(traj)  # (T + 1, n, 2)
        paths = [t[: steps[i] + 1, i].copy() for i in range(n)]
    return records, paths


def _run_fused(policy, cases, task, record_paths, bar, seeds):
    codes, steps, final, path, paths = policy.rust.run_episodes(
        task.config, cases, task.action_mode, task.flc_c, record_paths, seeds=core_seeds(seeds)
    )
    if bar is not None:
        bar.update(len(cases))
    return _records(cases, codes, steps, final, path), paths


def _run_single(policy, cases, task, record_paths, bar, seeds):
    envs = [TruckTrailerEnv(task) for _ in cases]
    n = len(cases)
    obs_list, paths, pos, length = [], [None] * n, [], []
    codes, steps = np.zeros(n, dtype=np.uint8), np.zeros(n, dtype=np.int64)
    final = np.zeros((n, 4), dtype=np.float64)
    for env, s, seed in zip(envs, cases, seeds, strict=True):
        o, info = env.reset(seed=seed, options={"state": tuple(float(v) for v in s)})
        obs_list.append(o)
        pos.append([(info["x"], info["y"])])
        length.append(0.0)
    alive = list(range(len(cases)))
    obs = np.array(obs_list, dtype=np.float32).reshape(-1, 4)
    while alive:
        acts = policy_actions(policy, obs[alive])
        still = []
        for j, i in enumerate(alive):
            o, _, term, trunc, info = envs[i].step(acts[j])
            obs[i] = o
            px, py = pos[i][-1]
            # sqrt(dx^2 + dy^2), as the vector and fused runners: the same path lengths, bit for bit
            dx, dy = float(info["x"]) - px, float(info["y"]) - py
            length[i] += math.sqrt(dx * dx + dy * dy)
            pos[i].append((info["x"], info["y"]))
            if term or trunc:
                codes[i], steps[i] = _CODE[info["outcome"]], info["steps"]
                final[i] = (info["x"], info["y"], info["alpha"], info["beta"])
                if record_paths:
                    paths[i] = np.array(pos[i], dtype=np.float64)
                pos[i] = None
                if bar is not None:
                    bar.update(1)
            else:
                if not record_paths:
                    pos[i] = pos[i][-1:]
                still.append(i)
        alive = still
    records = _records(cases, codes, steps, final, np.array(length, dtype=np.float64))
    return records, (paths if record_paths else None)


def perturbations(task: TaskSpec, noise_seed: int = 0) -> dict[str, Any]:
    """The report's record of the perturbations in force: ``params`` (if given), then every
    option set, in name order (``obs_noise`` followed by its ``noise_seed``), as JSON values."""
    out: dict[str, Any] = {}
    if task.params is not None:
        out["params"] = asdict(task.params)
    for name in sorted(task.options):
        out[name] = json.loads(json.dumps(task.options[name]))
        if name == "obs_noise":
            out["noise_seed"] = int(noise_seed)
    return out


def evaluate(
    policies: Sequence[Policy],
    suite: Suite,
    task: TaskSpec | None = None,
    *,
    dynamics: Sequence[str] = ("paper",),
    record_paths: bool = False,
    progress: bool | None = None,
    backend: str = "auto",
    runner: Callable[..., Any] | None = None,
    noise_seed: int = 0,
    **task_kwargs: Any,
) -> dict[str, Any]:
    """Runs every policy under every dynamics over ``suite``; returns the JSON report (with
    a private ``_paths`` entry per result when ``record_paths``). The task is ``task`` or the
    one ``task_kwargs`` make (``task_of``: ``tolerance``, ``tol_x``, ``tol_alpha``,
    ``max_steps``, the perturbations ``params``, ``obs_noise``, ``steer_rate``, see the
    module's Perturbations), the same for every policy, run under each of ``dynamics``.
    ``runner`` replaces ``run_episodes`` (called as ``runner(policy, cases, task,
    record_paths=, progress=, backend=)``, plus ``noise_seed=`` under observation noise;
    ``benchmark.distributed.evaluate_distributed`` uses it)."""
    if not policies:
        raise ValueError("no policies to evaluate")
    dyn = list(dict.fromkeys(dynamics))
    base = task_of(task, **task_kwargs)
    # Validated before any episode runs, under every dynamics.
    tasks = {d: TaskSpec.of(base, dynamics=d) for d in dyn}
    perturb = perturbations(base, noise_seed)
    # Only the noise seed in force goes to the runner (a custom one need not know it).
    extra = {"noise_seed": perturb["noise_seed"]} if "noise_seed" in perturb else {}
    results = []
    for d in dyn:
        for p in policies:
            episodes, paths = (runner or run_episodes)(
                p,
                suite.cases,
                tasks[d],
                record_paths=record_paths,
                progress=progress,
                backend=backend,
                **extra,
            )
            entry = {
                "name": p.name,
                "kind": p.kind,
                "mode": p.mode,
                "dynamics": d,
                "source": dict(p.source),
                "metrics": summarize(episodes),
                "episodes": episodes,
            }
            if paths is not None:
                entry["_paths"] = paths
            results.append(entry)
    comparisons = []
    for d in dyn:
        rows = [r for r in results if r["dynamics"] == d]
        comparisons += [compare(rows[0], r) for r in rows[1:]]
    cfg = tasks[dyn[-1]].config
    return {
        "schema": SCHEMA,
        "suite": suite.describe(),
        "config": {
            "dynamics": dyn,
            "tolerance": base.tolerance,
            "tol_x": cfg.tol_x,
            "tol_alpha": cfg.tol_alpha,
            "max_steps": cfg.max_episode_steps,
            "backend": "single" if backend == "single" else "vector",
            "truck_env_version": __version__,
            **perturb,
        },
        "policies": results,
        "comparisons": comparisons,
    }
