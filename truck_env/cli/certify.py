"""``truck-env certify``: feasibility labels of a suite (``truck_env.benchmark.labels``)."""

from __future__ import annotations

import argparse
import sys
import time

from truck_env.benchmark import labels as lab
from truck_env.benchmark.suites import SUITES, make_suite
from truck_env.gating.gate import check_output_path, write_text_atomic
from truck_env.reporting.report import machine


def add_parser(sub) -> argparse.ArgumentParser:
    c = sub.add_parser(
        "certify",
        help="label every case of a suite dockable or infeasible (with a checkable proof) or "
        "unproven",
        description="Search every case of a suite with the reference planner and write a "
        "versioned label file (truck-env/labels/1): dockable with the action sequence that "
        "docks, replayable bit for bit, infeasible with an interval proof that no action "
        "sequence of the mode docks (in setpoint mode through FLC_C and a value table), or "
        "unproven with the best attempt. --verify FILE replays every sequence in a fresh env "
        "and rechecks every proof (exit 1 if any fails, exit 2 if the file is for another "
        "suite version or other cases).",
    )
    c.add_argument("--verify", metavar="FILE", help="replay the proofs of a label file")
    c.add_argument("--suite", choices=SUITES, default="grid", help="built-in suite (grid)")
    c.add_argument("--episodes", type=int, default=1000, help="cases of random/hard (1000)")
    c.add_argument("--seed", type=int, default=0, help="seed of random/hard (0)")
    c.add_argument("--dynamics", choices=("paper", "kinematic"), default="paper")
    c.add_argument("--mode", choices=("steer", "setpoint"), default="steer")
    c.add_argument("--tolerance", choices=("standard", "strict"), default="standard")
    c.add_argument("--max-steps", type=int, default=1000, help="step limit (1000)")
    c.add_argument("--planner-seed", type=int, default=0, help="the planner's seed (0)")
    c.add_argument(
        "--budget", type=int, default=20000, help="CEM rollouts per case after the laws (20000)"
    )
    c.add_argument("--out", metavar="PATH", help="write the label file (required unless --verify)")
    c.set_defaults(func=run)
    return c


def _verify(path: str) -> int:
    data = lab.load(path)
    t0 = time.perf_counter()
    failures = lab.verify(data)
    dt = time.perf_counter() - t0
    n = data["suite"]["n"]
    for line in failures:
        print(f"truck-env: {line}", file=sys.stderr)
    c = data["counts"]
    print(
        f"verified {path}: {n - len(failures)} of {n} cases replay as labelled "
        f"({c['dockable']} dockable, {c['unproven']} unproven, {c['infeasible']} infeasible) "
        f"in {dt:.1f} s"
    )
    return 1 if failures else 0


def run(args: argparse.Namespace) -> int:
    if args.verify:
        return _verify(args.verify)
    if not args.out:
        raise ValueError("--out PATH is required (or --verify FILE)")
    check_output_path(args.out, "--out")
    if args.max_steps < 1:
        raise ValueError(f"invalid --max-steps {args.max_steps}: allowed an integer >= 1")
    suite = make_suite(args.suite, episodes=args.episodes, seed=args.seed)
    task = lab.Task(args.dynamics, args.mode, args.tolerance, max_steps=args.max_steps)
    t0 = time.perf_counter()
    data = lab.certify(suite, task, seed=args.planner_seed, budget=args.budget)
    dt = time.perf_counter() - t0
    write_text_atomic(args.out, lab.dumps(data), "--out")
    c = data["counts"]
    print(
        f"certified {suite.version} {suite.params or ''} ({len(suite)} cases), {args.dynamics}, "
        f"{args.mode}, {args.tolerance}: {c['dockable']} dockable, {c['unproven']} unproven, "
        f"{c['infeasible']} infeasible in {dt:.1f} s on {machine()}; wrote {args.out}"
    )
    return 0
