"""Statistics of a benchmark: the metrics of a list of episode records and the paired
comparison of two policies on the same cases.

## Metrics (per policy and dynamics; ``summarize``)

``n``; ``successes``; ``success_rate`` with ``success_ci95`` (Wilson score interval, z =
1.959964); ``outcome_counts`` and ``outcome_rates`` for every outcome; over episodes that
reached the dock line (docked or missed; ``n_dock_line``): ``final_abs_x_mean/std`` and
``final_abs_alpha_mean/std`` (sample std, 0 for one episode); ``steps_to_dock_mean`` and
``path_ratio_mean`` over docked episodes; ``docking_error_mean`` over all episodes. A mean over
no episodes is ``null``.

## Comparisons

Every policy against the first one, per dynamics, on the same cases: ``success_diff``
(policy minus baseline), McNemar's exact test on the paired outcomes (``b``: cases only the
baseline docked, ``c``: only the policy; two-sided binomial p with p = 1/2 over the ``b + c``
discordant cases): the right test, since both ran the same cases; and, for reference, the
unpaired pooled two-proportion z-test. ``significant`` is McNemar's ``p < 0.05``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import chain
from operator import itemgetter
from typing import Any

import numpy as np

from truck_env.config import OUTCOMES as _CODES

#: The outcomes an episode can end with (every core outcome but "running").
OUTCOMES = _CODES[1:]
_CODE = {o: i for i, o in enumerate(OUTCOMES)}


Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval for k successes in n trials (``(0, 1)`` when n = 0)."""
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for b and c discordant pairs."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1))
    return min(1.0, 2 * tail / 2**n)


def two_proportion_z(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """Pooled two-proportion z-test: ``(z, two-sided p)`` for p2 - p1."""
    if n1 == 0 or n2 == 0:
        return (0.0, 1.0)
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))
    if se == 0:
        return (0.0, 1.0)
    z = (k2 / n2 - k1 / n1) / se
    return (z, math.erfc(abs(z) / math.sqrt(2)))


def _mean(v: np.ndarray) -> float | None:
    return float(np.mean(v)) if len(v) else None


def _std(v: np.ndarray) -> float | None:
    if not len(v):
        return None
    return float(np.std(v, ddof=1)) if len(v) > 1 else 0.0


def summarize(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The metrics of a list of episode records (see the module docstring). Each field is
    read once, in C (``map`` and ``itemgetter``), and the means are numpy's over the same
    values in the same order as a loop over the records would give."""
    n = len(episodes)
    outcomes = list(map(itemgetter("outcome"), episodes))
    unknown = set(outcomes) - set(OUTCOMES)
    if unknown:
        raise ValueError(f"unknown outcomes {sorted(unknown)}: allowed {', '.join(OUTCOMES)}")
    counts = {o: outcomes.count(o) for o in OUTCOMES}
    k = counts["docked"]
    lo, hi = wilson_interval(k, n)
    code = np.fromiter(map(_CODE.__getitem__, outcomes), np.uint8, n)
    docked = code == _CODE["docked"]
    line = docked | (code == _CODE["missed"])
    finals = chain.from_iterable(map(itemgetter("final"), episodes))
    final = np.fromiter(finals, np.float64, 4 * n).reshape(n, 4)
    fx = np.abs(final[line, 0])
    fa = np.abs(final[line, 2])
    steps = np.fromiter(map(itemgetter("steps"), episodes), np.float64, n)
    # A ratio of None (no straight distance) is NaN here, and left out with it.
    ratio = _floats(episodes, "path_ratio")
    ratio = ratio[docked & ~np.isnan(ratio)]
    return {
        "n": n,
        "successes": k,
        "success_rate": k / n if n else None,
        "success_ci95": [lo, hi],
        "outcome_counts": counts,
        "outcome_rates": {o: (c / n if n else None) for o, c in counts.items()},
        "n_dock_line": int(np.count_nonzero(line)),
        "final_abs_x_mean": _mean(fx),
        "final_abs_x_std": _std(fx),
        "final_abs_alpha_mean": _mean(fa),
        "final_abs_alpha_std": _std(fa),
        "steps_to_dock_mean": _mean(steps[docked]),
        "path_ratio_mean": _mean(ratio),
        "docking_error_mean": _mean(_floats(episodes, "docking_error")),
    }


def _floats(episodes: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    """Field ``key`` of every record as float64, None as NaN."""
    try:
        return np.fromiter(map(itemgetter(key), episodes), np.float64, len(episodes))
    except TypeError:  # a None among them
        return np.array(list(map(itemgetter(key), episodes)), dtype=np.float64)


def compare(base: dict[str, Any], other: dict[str, Any]) -> dict[str, Any]:
    """Paired comparison of two results (``policies`` entries) on the same cases."""
    eb, eo = base["episodes"], other["episodes"]
    if len(eb) != len(eo) or any(a["start"] != b["start"] for a, b in zip(eb, eo, strict=True)):
        raise ValueError("comparisons need the same cases in the same order")
    sb = np.array([e["outcome"] == "docked" for e in eb], dtype=bool)
    so = np.array([e["outcome"] == "docked" for e in eo], dtype=bool)
    n = len(sb)
    b = int(np.sum(sb & ~so))
    c = int(np.sum(~sb & so))
    z, pz = two_proportion_z(int(sb.sum()), n, int(so.sum()), n)
    p = mcnemar_exact(b, c)
    return {
        "dynamics": other["dynamics"],
        "baseline": base["name"],
        "policy": other["name"],
        "n": n,
        "success_diff": (float(so.mean()) - float(sb.mean())) if n else 0.0,
        "mcnemar": {"b": b, "c": c, "p": p},
        "z_test": {"z": z, "p": pz},
        "significant": p < 0.05,
    }
