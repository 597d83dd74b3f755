"""``truck-env export-safe``: turn a Stable-Baselines3 model zip you trust into the archive
``truck-env eval --safe-load`` reads (``truck_env.benchmark.safe_load``)."""

from __future__ import annotations

import argparse
import json

from truck_env.benchmark.resolve import SB3_ALGOS
from truck_env.config import ACTION_MODES


def add_parser(sub) -> None:
    x = sub.add_parser(
        "export-safe",
        help="write a model's weights and architecture as a safe archive for --safe-load",
        description="Load a Stable-Baselines3 model zip you trust (SB3 unpickles it) and write "
        "OUT.zip holding only policy.pth (the policy's state_dict) and manifest.json (algo, "
        "mode, net_arch, activation, format), which `truck-env eval --model OUT.zip "
        "--safe-load` reads without unpickling anything.",
    )
    x.add_argument("src", metavar="IN.zip", help="the SB3 model (trusted: loading runs it)")
    x.add_argument("dst", metavar="OUT.zip", help="the safe archive to write")
    x.add_argument(
        "--mode",
        choices=ACTION_MODES,
        default="setpoint",
        help="the action mode the model was trained in (setpoint); recorded in the manifest",
    )
    x.add_argument(
        "--algo",
        choices=SB3_ALGOS,
        type=str.upper,
        help="the model's algorithm, recorded in the manifest (default: the first of PPO, SAC, "
        "TD3, A2C, DDPG that loads it; A2C loads as PPO and DDPG as TD3, which build the same "
        "policy, so give --algo to record the right name)",
    )
    x.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from truck_env.benchmark.safe_load import export_safe
    from truck_env.fileio import check_output_path

    check_output_path(args.dst, "export-safe")
    manifest = export_safe(args.src, args.dst, mode=args.mode, algo=args.algo)
    print(f"wrote {args.dst}: {json.dumps(manifest)}")
    return 0
