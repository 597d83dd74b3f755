"""The ``truck-env`` command: one module per subcommand, each with ``add_parser(sub)`` and
``run(args)``; argument parsing lives here only. The top layer of the package: it may import
every layer below (``docs/architecture.md``), and imports what a command needs only when it
runs, so ``truck-env eval`` never loads torch or Ray.
"""

from __future__ import annotations

import argparse
import sys

from truck_env.cli import (
    bench,
    certify,
    eval,
    export,
    export_safe,
    paper,
    rollout,
    sweep,
    train,
    tune,
)

COMMANDS = (rollout, eval, certify, export, export_safe, paper, bench, train, tune, sweep)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="truck-env", description="The truck-env command.")
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, FileNotFoundError) as e:
        print(f"truck-env: error: {e}", file=sys.stderr)
        return 2
