"""``truck-env bench``: step throughput against CartPole and a plain numpy implementation
(``truck_env.tools.throughput``)."""

from __future__ import annotations

import argparse
import json


def add_parser(sub) -> None:
    b = sub.add_parser(
        "bench", help="step throughput against CartPole and a plain numpy implementation"
    )
    b.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    b.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    b.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from truck_env.fileio import check_output_path, write_bytes_atomic
    from truck_env.tools.throughput import report
    from truck_env.tools.throughput import run as run_bench

    if args.json:
        check_output_path(args.json, "--json")
    results = run_bench(quick=args.quick)
    print(report(results))
    if args.json:
        text = json.dumps(results, indent=2, default=float) + "\n"
        write_bytes_atomic(args.json, text, "--json")
    return 0
