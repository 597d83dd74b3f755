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
    examples,
    export_safe,
    paper,
    rollout,
    sweep,
    train,
    tune,
)

COMMANDS = (rollout, eval, certify, export_safe, paper, bench, train, tune, sweep)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="truck-env",
        description="Evaluate, certify, train and gate docking controllers for the "
        "truck-and-trailer backer-upper problem. `truck-env COMMAND --help` shows a "
        "command's options and examples.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    examples.apply(sub)  # summaries, option groups and examples of every subcommand's --help
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, FileNotFoundError) as e:
        print(f"truck-env: error: {e}", file=sys.stderr)
        return 2
