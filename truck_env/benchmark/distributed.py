"""Distributed evaluation over Ray (the ``ray`` extra; ``truck-env eval --ray``).

``evaluate_distributed(policies, suite, ..., address=None)`` (``truck-env eval --ray
[--address ADDR]``) splits the suite's cases into contiguous shards, runs
``runner.run_episodes`` on each shard in a Ray task (one CPU each; every (policy, dynamics)
pair's shards are submitted at once), puts the episodes back in case order and builds the
report with ``runner.evaluate`` itself, so the report equals a local one case by case.
Policies travel to the workers pickled (the fuzzy policies, SB3 models and ``RLlibPolicy``
all pickle). Exact equality needs a policy whose action for a row does not depend on the
other rows of the batch: true of the fuzzy controllers (and the test checks it), but a torch
MLP (SB3, RLlib) can differ in the last float32 bit between batch shapes (BLAS picks other
kernels), and sharding changes the batches, so an episode can drift from the local one;
``shards=1`` runs each (policy, dynamics) pair whole in one task, as the local run does.

Ray is started locally with the machine's CPUs unless it is already running in the process
or ``address`` (``"auto"`` or ``"ray://host:10001"``) names a cluster to join.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import ray

from truck_env.benchmark.runner import BACKENDS, evaluate, run_episodes, task_of
from truck_env.config import TaskSpec
from truck_env.integrations.rllib_env import ensure_ray

__all__ = ["evaluate_distributed"]


@ray.remote(num_cpus=1)
def _run_shard(policy, cases: np.ndarray, task: TaskSpec, kwargs: dict[str, Any]):
    return run_episodes(policy, cases, task, **kwargs)


def _shards(n: int, k: int) -> list[slice]:
    k = max(1, min(k, n))
    bounds = [round(i * n / k) for i in range(k + 1)]
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def evaluate_distributed(
    policies: Sequence[Any],
    suite: Any,
    task: TaskSpec | None = None,
    *,
    dynamics: Sequence[str] = ("paper",),
    record_paths: bool = False,
    progress: bool | None = None,
    backend: str = "auto",
    address: str | None = None,
    shards: int | None = None,
    noise_seed: int = 0,
    **task_kwargs: Any,
) -> dict[str, Any]:
    """``runner.evaluate`` with the episodes run in Ray tasks: the same arguments (the task,
    a ``TaskSpec`` or ``evaluate``'s keyword arguments), the same report. ``shards``: pieces
    per (policy, dynamics) pair (default: the cluster's CPUs). The perturbations (``params``,
    ``obs_noise``, ``steer_rate``, ``noise_seed``) are ``evaluate``'s; each shard runs its
    cases with their suite indices (``case_offset``), so the noise, and the report, are those
    of one process."""

    del progress  # no progress bar across workers
    if not policies:
        raise ValueError("no policies to evaluate")
    dyn = list(dict.fromkeys(dynamics))
    base = task_of(task, **task_kwargs)
    # the errors evaluate gives, before anything is sent
    tasks = {d: TaskSpec.of(base, dynamics=d) for d in dyn}
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: allowed {', '.join(BACKENDS)}")
    ensure_ray(address)
    cases = np.ascontiguousarray(np.asarray(suite.cases, dtype=np.float64).reshape(-1, 4))
    k = shards or max(1, int(ray.cluster_resources().get("CPU", 1)))
    pieces = _shards(len(cases), k)
    cases_ref = [ray.put(cases[s]) for s in pieces]
    kw = dict(record_paths=record_paths, progress=False, backend=backend, noise_seed=noise_seed)
    pending: dict[tuple[int, str], list] = {}
    for d in dyn:
        for i, p in enumerate(policies):
            pref = ray.put(p)
            pending[(i, d)] = [
                _run_shard.remote(pref, c, tasks[d], dict(kw, case_offset=s.start))
                for c, s in zip(cases_ref, pieces, strict=True)
            ]
    index = {id(p): i for i, p in enumerate(policies)}

    def gathered(policy, _cases, task, **_kw):
        parts = ray.get(pending[(index[id(policy)], task.dynamics)])
        episodes, paths = [], [] if record_paths else None
        for s, (eps, ps) in zip(pieces, parts, strict=True):
            for e in eps:
                e["case"] += s.start
            episodes += eps
            if paths is not None:
                paths += ps
        return episodes, paths

    return evaluate(
        policies, suite, base, dynamics=dyn, record_paths=record_paths, progress=False,
        backend=backend, runner=gathered, noise_seed=noise_seed,
    )  # fmt: skip
