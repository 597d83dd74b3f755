"""Robustness suites: the cases of a suite under perturbed rigs, observation noise and a
steering rate limit (``truck-env eval --robust``).

A controller tuned or trained on the nominal rig (cab 2, trailer 8, exact observations,
instant steering) meets a rig it did not see. Each **perturbation** runs every case of the
suite again, with the env options it names; the report gives, per policy, dynamics and
perturbation, the success rate (Wilson 95% interval) and the paired change against the same
policy on the nominal rig (McNemar's exact test on the same cases).

The perturbations are versioned (``ROBUST_VERSION``) like the suites: a change of any of them
is a new version, so stored reports stay comparable.

| name | what changes | env options |
|---|---|---|
| ``trailer-6`` | trailer length 6 (nominal 8) | ``params={"trailer_length": 6}`` |
| ``trailer-10`` | trailer length 10 | ``params={"trailer_length": 10}`` |
| ``cab-1.5`` | cab length 1.5 (nominal 2) | ``params={"cab_length": 1.5}`` |
| ``cab-2.5`` | cab length 2.5 | ``params={"cab_length": 2.5}`` |
| ``obs-noise`` | observation noise | ``obs_noise={"x": 1, "y": 1, "alpha": 2, "beta": 2}`` |
| ``steer-rate`` | steering rate limit | ``steer_rate=5`` |

Noise: Gaussian, sigma in length units and degrees per state component. Rate limit: degrees
per step (the steering range is +-30).

The noise of case ``i`` is drawn from a stream seeded by ``(noise_seed, i)`` in the core, so
a report is the same whatever the batch size, the thread split or the path (fused or per-step).
The feasibility labels (the ceiling) certify the nominal rig only: perturbed rows have none.

JSON (``report["robustness"]`` in ``truck-env eval --json``)::

    {"version": 1, "noise_seed": 0,
     "perturbations": [{"name", "description", "options"}, ...],
     "results": [{"policy", "dynamics", "perturbation", "n", "successes", "success_rate",
                  "success_ci95", "outcome_counts", "nominal_success_rate", "change",
                  "mcnemar": {"b", "c", "p"}, "significant"}, ...]}
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from truck_env.benchmark.resolve import Policy
from truck_env.benchmark.stats import compare

#: Bumped whenever a perturbation changes.
ROBUST_VERSION = 1


@dataclass(frozen=True)
class Perturbation:
    """One robustness condition: a name, what it is, and the env options that make it."""

    name: str
    description: str
    options: dict[str, Any] = field(default_factory=dict)


PERTURBATIONS: tuple[Perturbation, ...] = (
    Perturbation("trailer-6", "trailer length 6 (nominal 8)", {"params": {"trailer_length": 6.0}}),
    Perturbation(
        "trailer-10", "trailer length 10 (nominal 8)", {"params": {"trailer_length": 10.0}}
    ),
    Perturbation("cab-1.5", "cab length 1.5 (nominal 2)", {"params": {"cab_length": 1.5}}),
    Perturbation("cab-2.5", "cab length 2.5 (nominal 2)", {"params": {"cab_length": 2.5}}),
    Perturbation(
        "obs-noise",
        "Gaussian observation noise, sigma x 1, y 1, alpha 2 deg, beta 2 deg",
        {"obs_noise": {"x": 1.0, "y": 1.0, "alpha": 2.0, "beta": 2.0}},
    ),
    Perturbation("steer-rate", "steering rate limit 5 deg per step", {"steer_rate": 5.0}),
)

NAMES = tuple(p.name for p in PERTURBATIONS)


def select(names: Sequence[str] | None) -> tuple[Perturbation, ...]:
    """The perturbations called ``names`` (all of them for None or empty), in table order."""
    if not names:
        return PERTURBATIONS
    unknown = [n for n in names if n not in NAMES]
    if unknown:
        raise ValueError(f"unknown perturbation {unknown[0]!r}: allowed {', '.join(NAMES)}")
    return tuple(p for p in PERTURBATIONS if p.name in set(names))


def robustness(
    nominal: dict[str, Any],
    policies: Sequence[Policy],
    suite: Any,
    *,
    evaluate: Callable[..., dict[str, Any]],
    perturbations: Sequence[Perturbation] = PERTURBATIONS,
    noise_seed: int = 0,
    **task: Any,
) -> dict[str, Any]:
    """The robustness block for ``nominal``, the report of ``evaluate(policies, suite, **task)``:
    the same run under every perturbation, each result paired with the same policy and
    dynamics of ``nominal``."""
    base = {(r["name"], r["dynamics"]): r for r in nominal["policies"]}
    results = []
    for pert in perturbations:
        rep = evaluate(policies, suite, noise_seed=noise_seed, **task, **pert.options)
        for r in rep["policies"]:
            ref = base[(r["name"], r["dynamics"])]
            cmp = compare(ref, r)
            m = r["metrics"]
            results.append(
                {
                    "policy": r["name"],
                    "dynamics": r["dynamics"],
                    "perturbation": pert.name,
                    "n": m["n"],
                    "successes": m["successes"],
                    "success_rate": m["success_rate"],
                    "success_ci95": m["success_ci95"],
                    "outcome_counts": m["outcome_counts"],
                    "nominal_success_rate": ref["metrics"]["success_rate"],
                    "change": cmp["success_diff"],
                    "mcnemar": cmp["mcnemar"],
                    "significant": cmp["significant"],
                }
            )
    return {
        "version": ROBUST_VERSION,
        "noise_seed": noise_seed,
        "perturbations": [
            {"name": p.name, "description": p.description, "options": p.options}
            for p in perturbations
        ],
        "results": results,
    }


def format_robustness(block: dict[str, Any], nominal: dict[str, Any]) -> str:
    """A table: one row per policy and dynamics, the nominal success rate, then each
    perturbation's success rate and its change (``*``: significant, McNemar p < 0.05)."""
    names = [p["name"] for p in block["perturbations"]]
    head = ["policy", "dynamics", "nominal", *names]
    by_key = {(x["policy"], x["dynamics"], x["perturbation"]): x for x in block["results"]}
    rows = []
    for r in nominal["policies"]:
        row = [r["name"], r["dynamics"], f"{r['metrics']['success_rate']:.3f}"]
        for n in names:
            e = by_key[(r["name"], r["dynamics"], n)]
            star = "*" if e["significant"] else ""
            row.append(f"{e['success_rate']:.3f} ({e['change']:+.3f}{star})")
        rows.append(row)
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(head)]
    lines = [
        f"robustness (suite version {nominal['suite'].get('version')}, perturbations "
        f"v{block['version']}, noise seed {block['noise_seed']}): success rate (change against "
        "nominal; * McNemar p < 0.05)",
        "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)),
    ]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    lines += [f"  {p['name']}: {p['description']}" for p in block["perturbations"]]
    return "\n".join(lines)
