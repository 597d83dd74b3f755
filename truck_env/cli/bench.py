"""``truck-env bench``: step throughput against CartPole and a plain numpy implementation
(``truck_env.tools.throughput``)."""

from __future__ import annotations

import argparse
import json
import sys


def add_parser(sub) -> None:
    b = sub.add_parser(
        "bench",
        help="step throughput against CartPole and a plain numpy implementation",
        description="Measure env steps per second against Gymnasium's CartPole and a plain "
        "numpy implementation of the same dynamics, and the evaluation's throughput, all in "
        "one process.",
    )
    out = b.add_argument_group("output")
    out.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    run_opts = b.add_argument_group("run")
    run_opts.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    run_opts.add_argument(
        "--check",
        action="store_true",
        help="also print the maintainers' speed targets (ratios); exit 1 if a measured one is"
        " missed",
    )
    b.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from truck_env.fileio import check_output_path, write_bytes_atomic
    from truck_env.tools.throughput import missed, report
    from truck_env.tools.throughput import run as run_bench

    if args.json:
        check_output_path(args.json, "--json")
    results = run_bench(quick=args.quick)
    print(report(results, check=args.check))
    if args.json:
        text = json.dumps(results, indent=2, default=float) + "\n"
        write_bytes_atomic(args.json, text, "--json")
    if args.check:
        failed = missed(results)
        for t in failed:
            print(
                f"bench: target missed: {t['target']} {t['ratio']:.2f}x < {t['needed']}x",
                file=sys.stderr,
            )
        return 1 if failed else 0
    return 0
