"""Benchmark your own controller, given as a Python function, against the fuzzy cascade, and
draw its success map on the 135-case grid.

A policy is any callable from normalised observations ``(n, 4)`` (``x / 100``,
``2 y / y_max - 1``, ``alpha / 180``, ``beta / 90``) to actions ``(n, 1)`` in [-1, 1], in an
action mode: here ``setpoint`` (the action is the hitch-angle setpoint, scaled to 30 degrees;
the env's FLC_C steers to it).

    python examples/benchmark_custom_controller.py           # grid and 2000 random cases
    python examples/benchmark_custom_controller.py --quick   # grid and 200 (what CI runs)

The success maps need the plot extra (matplotlib); without it only the tables are printed.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import numpy as np

from truck_env.benchmark import Policy, evaluate, make_suite, resolve_policies
from truck_env.reporting import format_table


def proportional(obs: np.ndarray) -> np.ndarray:
    """A hitch-angle setpoint proportional to the lateral offset less the heading (it docks
    every grid case; FLC_T does better on the hard suite)."""
    x, alpha = obs[:, 0], obs[:, 2]
    return np.clip(4.0 * x - 4.0 * alpha, -1.0, 1.0).reshape(-1, 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer random cases (CI)")
    p.add_argument("--out", default="out/custom_controller", help="directory for the maps")
    args = p.parse_args(argv)

    mine = Policy("proportional", "setpoint", proportional)
    policies = [*resolve_policies(["fuzzy"]), mine]
    grid = evaluate(policies, make_suite("grid"), progress=False)
    print(format_table(grid))
    episodes = 200 if args.quick else 2000
    print(format_table(evaluate(policies, make_suite("random", episodes=episodes), progress=False)))
    if importlib.util.find_spec("matplotlib") is None:
        print("success maps skipped: pip install 'truck-env[plot]'")
        return 0
    from truck_env.reporting.plots import plot_report

    for path in plot_report(grid, Path(args.out)):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
