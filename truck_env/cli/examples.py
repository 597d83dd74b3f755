"""The help text of every ``truck-env`` subcommand beyond its options: a summary where the
command module gives none, the option groups of the commands that define their options flat,
and two or three examples (the epilog). ``apply`` sets them on the parsers after
``add_parser``; ``docs/reference/cli.md`` is generated from the result, and
``tests/test_cli_help.py`` checks that every subcommand has them and that every example parses.
"""

from __future__ import annotations

import argparse
import textwrap

# A summary for the commands whose parser has no description of its own.
SUMMARIES: dict[str, str] = {
    "rollout": "Run one seeded episode with random actions and print its outcome.",
    "paper": "Reproduce the paper's Figs 9 to 11: FLC_T alone (hitch mode) and the cascade "
    "(setpoint mode) from its three start states, printing outcomes and saving one PNG per case.",
    "train": "Train a Stable-Baselines3 (or RLlib) agent from a TOML config, evaluating it "
    "periodically beside the fuzzy baseline.",
    "tune": "Tune the membership functions of FLC_T and FLC_C with CMA-ES (the rules stay the "
    "paper's) on seeded hard states, and write the tuned FLL files.",
}

# Option groups (title -> option strings) for the commands that define their options flat.
GROUPS: dict[str, dict[str, list[str]]] = {
    "rollout": {"episode": ["--seed", "--mode", "--dynamics"]},
    "certify": {
        "suite": ["--suite", "--episodes", "--seed"],
        "task": ["--dynamics", "--mode", "--tolerance", "--max-steps"],
        "search": ["--planner-seed", "--budget"],
        "files": ["--out", "--verify"],
    },
    "export": {"model": ["--mode", "--algo", "--dynamics"]},
    "export-safe": {"model": ["--mode", "--algo"]},
    "paper": {
        "controllers": ["--dynamics", "--fll-t", "--fll-c"],
        "output": ["--out", "--no-plot", "--check"],
    },
    "train": {
        "run": ["--seed", "--timesteps", "-i", "--eval-every"],
        "output": ["--out", "--tensorboard", "--no-progress", "--verbose"],
        "backend": ["--backend", "--address"],
    },
    "tune": {
        "search": ["--iterations", "--sigma", "--seed"],
        "training cases": ["--episodes", "--train-seed", "--dynamics"],
        "controllers": ["--fll-t", "--fll-c", "--out"],
    },
    "sweep": {
        "output": ["--out", "--name", "--resume", "--verbose"],
        "cluster": ["--address"],
    },
}

# Two or three examples per command; each line after "$ " must parse (the test runs them
# through build_parser).
EXAMPLES: dict[str, list[tuple[str, str]]] = {
    "rollout": [
        ("one random episode in steer mode", "truck-env rollout --seed 0"),
        ("setpoint mode, kinematic dynamics",
         "truck-env rollout --seed 3 --mode setpoint --dynamics kinematic"),
    ],
    "eval": [
        ("the fuzzy cascade on the 135-case grid", "truck-env eval --policy fuzzy --suite grid"),
        ("a model against the cascade, gated for CI",
         "truck-env eval --model agent.zip --safe-load --compare fuzzy --suite random "
         "--episodes 2000 --baseline base.json --junit junit.xml"),
        ("your own controller (a Python callable), strict tolerance",
         "truck-env eval --policy mypkg.ctrl:act --mode steer --suite grid --tolerance strict "
         "--min-success 0.95"),
    ],
    "certify": [
        ("label the hard suite (the ceiling)",
         "truck-env certify --suite hard --episodes 2000 --seed 0 --mode steer --out hard.json"),
        ("recheck every proof of a label file", "truck-env certify --verify hard.json"),
    ],
    "export": [
        ("an SB3 agent as ONNX, evaluated in Rust without PyTorch",
         "truck-env export agent.zip agent.onnx --mode setpoint --dynamics paper"),
        ("say the algorithm", "truck-env export agent.zip agent.onnx --algo TD3"),
    ],
    "export-safe": [
        ("make a model loadable with --safe-load", "truck-env export-safe agent.zip safe.zip"),
        ("say the action mode and algorithm",
         "truck-env export-safe agent.zip safe.zip --mode setpoint --algo TD3"),
    ],
    "paper": [
        ("the three figures with the paper's dynamics", "truck-env paper --out out/paper"),
        ("the kinematic model, print only", "truck-env paper --dynamics kinematic --no-plot"),
    ],
    "bench": [
        ("a short run", "truck-env bench --quick"),
        ("a full run, figures to JSON", "truck-env bench --json bench.json"),
        ("a full run with the maintainers' targets", "truck-env bench --check"),
    ],
    "train": [
        ("PPO in setpoint mode", "truck-env train baselines/configs/ppo_setpoint_paper.toml"),
        ("another seed, with TensorBoard logs",
         "truck-env train baselines/configs/ppo_residual_paper.toml --seed 1 --tensorboard tb/"),
        ("RLlib PPO", "truck-env train baselines/configs/rllib_ppo_setpoint_paper.toml"),
    ],
    "tune": [
        ("tune both controllers", "truck-env tune --out out/tuned"),
        ("a short search", "truck-env tune --iterations 5 --episodes 50 --out out/tuned"),
    ],
    "sweep": [
        ("a local Ray Tune sweep", "truck-env sweep baselines/sweeps/ppo_setpoint_paper.toml"),
        ("resume it after an interruption",
         "truck-env sweep baselines/sweeps/ppo_setpoint_paper.toml --resume"),
        ("on a running Ray cluster",
         "truck-env sweep baselines/sweeps/ppo_setpoint_paper.toml --address auto "
         "--out /shared/sweeps"),
    ],
}  # fmt: skip


def epilog(name: str) -> str:
    """The epilog text of one subcommand (its examples)."""
    lines = ["examples:"]
    for what, cmd in EXAMPLES[name]:
        lines += [f"  # {what}", f"  $ {cmd}"]
    return "\n".join(lines)


def _regroup(parser: argparse.ArgumentParser, groups: dict[str, list[str]]) -> None:
    """Move options from the parser's default group into named groups (in order)."""
    by_flag = {s: a for a in parser._actions for s in a.option_strings}
    for title, flags in groups.items():
        group = parser.add_argument_group(title)
        for flag in flags:
            action = by_flag[flag]
            for g in parser._action_groups:
                if action in g._group_actions and g is not group:
                    g._group_actions.remove(action)
            group._group_actions.append(action)


def apply(subparsers: argparse._SubParsersAction) -> None:
    """Set every subcommand's summary, option groups and examples."""
    for name, parser in subparsers.choices.items():
        if parser.description is None and name in SUMMARIES:
            parser.description = SUMMARIES[name]
        if name in GROUPS:
            _regroup(parser, GROUPS[name])
        if name in EXAMPLES:
            # The raw formatter keeps the examples' lines; the summary is wrapped here instead.
            if parser.description:
                parser.description = textwrap.fill(" ".join(parser.description.split()), 78)
            parser.epilog = epilog(name)
            parser.formatter_class = argparse.RawDescriptionHelpFormatter


def cli_markdown() -> str:
    """The generated part of the command-line page (``docs/reference/cli.md``, filled in by
    the docs build): every subcommand's ``--help`` as argparse prints it, at a fixed width."""
    import os

    from truck_env.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        p = build_parser()
        (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        helps = {a.dest: a.help for a in sub._choices_actions}
        out = ["```text", p.format_help().rstrip(), "```"]
        for name, parser in sub.choices.items():
            out += ["", f"## truck-env {name}", "", f"{helps[name]}.", "", "```text",
                    parser.format_help().rstrip(), "```"]  # fmt: skip
        return "\n".join(out) + "\n"
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old
