"""``truck-env tune``: CMA-ES over FLC_T/FLC_C breakpoints (``truck_env.training.fuzzy_cmaes``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from truck_env.fuzzy import FuzzyController
from truck_env.training.fuzzy_cmaes import tune


def run(args: argparse.Namespace) -> int:
    start = None
    if args.fll_t or args.fll_c:
        start = (
            FuzzyController.from_fll(args.fll_t or "").to_fll()
            if args.fll_t
            else FuzzyController.default("flc_t").to_fll(),
            FuzzyController.from_fll(args.fll_c).to_fll()
            if args.fll_c
            else FuzzyController.default("flc_c").to_fll(),
        )
    r = tune(args.iterations, args.episodes, args.train_seed, args.sigma, args.seed,
             args.dynamics, start)  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = (
        "# Tuned by `truck-env tune --iterations {it} --episodes {ep} --train-seed {ts} "
        "--sigma {sg} --seed {sd} --dynamics {dy}`:\n"
        "# CMA-ES over the term breakpoints (rules unchanged, the paper's), objective = docked\n"
        "# fraction under standard + strict tolerances on {n} seeded `hard` states; "
        "{a:.4f} -> {b:.4f}.\n"
    ).format(it=args.iterations, ep=args.episodes, ts=args.train_seed, sg=args.sigma,
             sd=args.seed, dy=args.dynamics, n=r["suite"]["cases"], a=r["start"],
             b=r["best"])  # fmt: skip
    for name in ("flc_t", "flc_c"):
        text = r[name]
        (out / f"{name}.fll").write_text(header + text)
    print(
        f"objective {r['start']:.4f} -> {r['best']:.4f} after {r['evaluations']} evaluations "
        f"in {r['wall_s']:.0f} s; wrote {out / 'flc_t.fll'} and {out / 'flc_c.fll'}"
    )
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("tune", help="CMA-ES over FLC_T/FLC_C breakpoints (rules unchanged)")
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--episodes", type=int, default=300, help="training cases (hard suite)")
    p.add_argument("--train-seed", type=int, default=777)
    p.add_argument("--sigma", type=float, default=0.005, help="step, as a fraction of ranges")
    p.add_argument("--seed", type=int, default=0, help="CMA-ES seed")
    p.add_argument("--dynamics", choices=("paper", "kinematic"), default="paper")
    p.add_argument("--fll-t", help="start from this FLC_T")
    p.add_argument("--fll-c", help="start from this FLC_C")
    p.add_argument("--out", default="out/tuned")
    p.set_defaults(func=run)
