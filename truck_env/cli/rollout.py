"""``truck-env rollout``: one seeded random-policy episode, printing its outcome."""

from __future__ import annotations

import argparse

import numpy as np

from truck_env.config import ACTION_MODES
from truck_env.env import TruckTrailerEnv


def run(args: argparse.Namespace) -> int:
    env = TruckTrailerEnv(action_mode=args.mode, dynamics=args.dynamics)
    rng = np.random.default_rng(args.seed)
    obs, info = env.reset(seed=args.seed)
    start = (info["x"], info["y"], info["alpha"], info["beta"])
    total = 0.0
    while True:
        action = rng.uniform(-1, 1, size=(1,)).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            break
    print(
        f"rollout seed={args.seed} mode={args.mode} dynamics={args.dynamics} "
        f"start=(x={start[0]:.2f}, y={start[1]:.2f}, alpha={start[2]:.2f}, beta={start[3]:.2f})"
    )
    print(
        f"outcome={info['outcome']} steps={info['steps']} return={total:.3f} "
        f"final=(x={info['x']:.2f}, y={info['y']:.2f}, alpha={info['alpha']:.2f}, "
        f"beta={info['beta']:.2f})"
    )
    return 0


def add_parser(sub) -> None:
    r = sub.add_parser("rollout", help="one seeded random-policy episode, printing its outcome")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--mode", choices=ACTION_MODES, default="steer")
    r.add_argument("--dynamics", choices=("paper", "kinematic"), default="paper")
    r.set_defaults(func=run)
