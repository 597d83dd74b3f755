"""``truck-env export``: a learned policy's deterministic actor as an ONNX graph
(``truck_env.training.onnx_export``), which ``truck-env eval --model OUT.onnx`` runs in Rust
without PyTorch."""

from __future__ import annotations

import argparse
import json

from truck_env.benchmark.models import SB3_ALGOS
from truck_env.config import ACTION_MODES, DYNAMICS


def add_parser(sub) -> None:
    x = sub.add_parser(
        "export",
        help="write a model's deterministic actor as an ONNX policy (eval runs it without torch)",
        description="Load a Stable-Baselines3 model zip you trust (SB3 unpickles it) and write "
        "OUT.onnx: its deterministic actor (PPO/A2C: the clipped mean; SAC: the squashed "
        "mean; TD3/DDPG: the actor), observations (n, 4) float32 -> actions (n, 1), with the "
        "action mode, dynamics, algorithm and truck-env version in its metadata. The graph is "
        "checked against the model's predict before it is written. Needs torch and onnx "
        "(pip install 'truck-env[sb3,onnx]'); evaluating OUT.onnx needs neither.",
    )
    x.add_argument("src", metavar="MODEL.zip", help="the SB3 model (trusted: loading runs it)")
    x.add_argument("dst", metavar="OUT.onnx", help="the ONNX file to write")
    x.add_argument(
        "--mode",
        choices=ACTION_MODES,
        default="setpoint",
        help="the action mode the model was trained in (setpoint); recorded in the metadata",
    )
    x.add_argument(
        "--algo",
        choices=(*SB3_ALGOS, "DAGGER"),
        type=str.upper,
        help="the model's algorithm (default: the first of PPO, SAC, TD3, A2C, DDPG that loads "
        "it); recorded in the metadata",
    )
    x.add_argument(
        "--dynamics",
        choices=DYNAMICS,
        help="the dynamics the model was trained on, recorded in the metadata",
    )
    x.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.dst.endswith(".onnx"):
        raise ValueError(f"export: OUT must end in .onnx, got {args.dst!r}")
    from truck_env.training.onnx_export import export_onnx

    meta = export_onnx(args.src, args.dst, mode=args.mode, algo=args.algo, dynamics=args.dynamics)
    print(f"wrote {args.dst}: {json.dumps(meta)}")
    return 0
