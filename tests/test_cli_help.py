"""Help text as documentation: every ``truck-env`` subcommand has a summary, grouped options
and examples that parse; and the product text (README, docs, RESULTS.md, the CLI's output)
carries no development history."""

import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from truck_env.cli import build_parser, examples

ROOT = Path(__file__).resolve().parents[1]


def _subparsers(p: argparse.ArgumentParser) -> argparse._SubParsersAction:
    (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return sub


COMMANDS = sorted(_subparsers(build_parser()).choices)


def test_every_command_is_listed_with_a_one_line_summary():
    sub = _subparsers(build_parser())
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert set(helps) == set(COMMANDS)
    for name in COMMANDS:
        assert helps[name] and "\n" not in helps[name], name
        assert sub.choices[name].description, f"{name} has no description"


@pytest.mark.parametrize("name", COMMANDS)
def test_help_has_groups_and_examples_that_parse(name):
    p = build_parser()
    sp = _subparsers(p).choices[name]
    # Every option but --help sits in a named group, not argparse's catch-all "options".
    default = [g for g in sp._action_groups if g.title == "options"]
    flat = [a for g in default for a in g._group_actions if "-h" not in a.option_strings]
    assert flat == [], f"{name}: options outside a group: {[a.option_strings for a in flat]}"
    assert len(sp._action_groups) >= 3, name  # positionals, options, at least one group
    cmds = examples.EXAMPLES[name]
    assert 2 <= len(cmds) <= 3, name
    text = sp.format_help()
    assert "examples:" in text
    for what, cmd in cmds:
        assert f"$ {cmd}" in text and what in text
        argv = shlex.split(cmd)
        assert argv[:2] == ["truck-env", name]
        args = p.parse_args(argv[1:])  # exits (SystemExit) if it does not parse
        assert args.command == name and callable(args.func)


def test_examples_cover_only_real_commands():
    assert set(examples.EXAMPLES) == set(COMMANDS)
    assert set(examples.GROUPS) <= set(COMMANDS) and set(examples.SUMMARIES) <= set(COMMANDS)


# The development-history check of the product text: no "session", no issue numbers, no commit
# hashes (seven hex digits standing alone).
HISTORY = re.compile(r"session|issue [0-9]|\b[0-9a-f]{7}\b", re.I)


def _history(text: str) -> list[str]:
    return [line for line in text.splitlines() if HISTORY.search(line)]


def _product_files() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "baselines" / "results" / "RESULTS.md"]
    files += sorted((ROOT / "docs").rglob("*.md"))
    return files


@pytest.mark.parametrize("path", _product_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_product_text_has_no_development_history(path):
    assert _history(path.read_text()) == []


def test_cli_output_has_no_development_history():
    p = build_parser()
    texts = [p.format_help()] + [sp.format_help() for sp in _subparsers(p).choices.values()]
    from truck_env.tools import throughput as bench

    r = bench.run(quick=True, sizes=(1, 16), modes=("steer",))
    texts += [bench.report(r), bench.report(r, check=True)]
    out = subprocess.run(
        [sys.executable, "-m", "truck_env.cli", "eval", "--policy", "fuzzy", "--suite", "paper",
         "--no-progress"],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    texts += [out.stdout, out.stderr]
    assert [line for t in texts for line in _history(t)] == []
