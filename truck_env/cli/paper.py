"""``truck-env paper``: the paper's Figs 9 to 11, FLC_T alone and the cascade, as PNGs
(``truck_env.tools.paper_figures``)."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from truck_env.tools.paper_figures import plot_case, run_paper


def run(args: argparse.Namespace) -> int:
    if not args.no_plot and importlib.util.find_spec("matplotlib") is None:
        raise ValueError(
            "truck-env paper saves PNGs with matplotlib: pip install 'truck-env[plot]' "
            "(or --no-plot to print only)"
        )
    results = run_paper(args.dynamics, args.fll_t, args.fll_c)
    out_dir = Path(args.out)
    if not args.no_plot:
        out_dir.mkdir(parents=True, exist_ok=True)
    print(f"The paper's cases (Figs 9 to 11), dynamics={args.dynamics}")
    print(f"{'case':6} {'run':34} {'outcome':13} {'steps':>5} {'x':>7} {'alpha':>7}")
    failures = 0
    for name, runs in results.items():
        for run in runs:
            fx, _, fa, _ = run.final
            failures += run.outcome != "docked"
            print(f"{name:6} {run.label:34} {run.outcome:13} {run.steps:5d} {fx:7.2f} {fa:7.2f}")
        if not args.no_plot:
            print(f"       saved {plot_case(out_dir, name, runs)}")
    return 0 if failures == 0 or not args.check else 1


def add_parser(sub) -> None:
    p = sub.add_parser(
        "paper", help="run the paper's Figs 9 to 11 (FLC_T alone and the cascade), save PNGs"
    )
    p.add_argument("--dynamics", choices=("paper", "kinematic"), default="paper")
    p.add_argument("--out", default="out/paper", help="directory for the PNGs (out/paper)")
    p.add_argument("--no-plot", action="store_true", help="print only")
    p.add_argument("--fll-t", help="your FLC_T as an FLL file")
    p.add_argument("--fll-c", help="your FLC_C as an FLL file")
    p.add_argument("--check", action="store_true", help="exit 1 unless every run docks")
    p.set_defaults(func=run)
