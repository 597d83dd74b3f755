"""``truck-env sweep``: a Ray Tune search over a training config
(``truck_env.training.ray_tune``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from truck_env.training.ray_tune import load_sweep, run_sweep


def run(args: argparse.Namespace) -> int:
    sweep = load_sweep(args.config)
    if args.name:
        sweep["name"] = args.name
    t = run_sweep(sweep, out=args.out, address=args.address, resume=args.resume,
                  verbose=args.verbose)  # fmt: skip
    d = Path(args.out).resolve() / sweep["name"]
    print((d / "results.md").read_text().split("\n## eval")[0].rstrip())
    if t["best"]:
        print(f"\nbest by {t['metric']}: {t['best']['trial']} ({t['best'][t['metric']]:.4g}); "
              f"fuzzy success {t['fuzzy_success_rate']:.3f}")  # fmt: skip
    print(f"wrote {d / 'results.csv'}, {d / 'results.json'}, {d / 'results.md'}")
    if any(r["status"] != "ok" for r in t["trials"]):
        print(f"some trials did not finish: rerun with --resume to continue {d}")
    return 0


def add_parser(sub) -> argparse.ArgumentParser:
    """Adds ``truck-env sweep`` to the CLI's subparsers."""
    p = sub.add_parser(
        "sweep",
        help="Ray Tune search over seeds and hyperparameters (needs the ray extra)",
        description="Train a config under a Ray Tune search space, evaluate every trial on a "
        "fixed suite and gather one table (see baselines/sweeps/).",
    )
    p.add_argument("config", help="a sweep TOML, e.g. baselines/sweeps/ppo_setpoint_seeds.toml")
    p.add_argument("--out", default="runs/sweeps", help="Tune storage directory (runs/sweeps)")
    p.add_argument("--name", help="experiment name (the sweep file's stem)")
    p.add_argument("--address", help="join a running Ray cluster (auto, ray://head:10001)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    p.add_argument("--verbose", type=int, default=1, help="Tune's verbosity (0 to 3)")
    p.set_defaults(func=run)
    return p
