"""The ``truck-env`` command: one module per subcommand, each with ``add_parser(sub)`` and
``run(args)``; argument parsing lives here only. The top layer of the package: it may import
every layer below (``docs/architecture.md``), and imports what a command needs only when it
runs, so ``truck-env eval`` never loads torch or Ray.
"""

from __future__ import annotations

import argparse
import sys
import traceback

from truck_env.cli import (
    bench,
    certify,
    eval,
    examples,
    export,
    export_safe,
    paper,
    rollout,
    sweep,
    train,
    tune,
)

COMMANDS = (rollout, eval, certify, export, export_safe, paper, bench, train, tune, sweep)


#: Exit codes: the gate passed, the gate failed, bad input or usage, an internal error.
EXIT_OK, EXIT_GATE, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="truck-env",
        description="Evaluate, certify, train and gate docking controllers for the "
        "truck-and-trailer backer-upper problem. `truck-env COMMAND --help` shows a "
        "command's options and examples. Exit codes: 0 passed, 1 a gate failed, 2 bad input "
        "or usage (one line on stderr), 3 an internal error (one line; --debug for the "
        "traceback).",
    )
    p.add_argument(
        "--debug", action="store_true", help="print the traceback of an internal error (exit 3)"
    )
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    examples.apply(sub)  # summaries, option groups and examples of every subcommand's --help
    return p


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text or type(e).__name__


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, FileNotFoundError) as e:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"truck-env: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("truck-env: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the one place every other failure is reported
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(
            f"truck-env: internal error: {type(e).__name__}: {_one_line(e)} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
