"""``truck-env train``: an SB3 (or RLlib) agent from a TOML config (``truck_env.training``)."""

from __future__ import annotations

import argparse
import os

from truck_env.training.schema import load_config, load_rllib_config


def run(args: argparse.Namespace) -> int:
    from truck_env.training.sb3_train import train

    if args.backend == "rllib":
        return run_rllib(args)
    cfg = load_config(args.config)
    if cfg.get("backend") == "rllib":
        return run_rllib(args)
    s = train(
        cfg,
        seed=args.seed,
        total_timesteps=args.timesteps,
        out=args.out,
        tensorboard=args.tensorboard,
        progress=not args.no_progress and os.isatty(2),
        evaluate_every=args.eval_every,
        verbose=args.verbose,
        init=args.trained_agent,
    )
    last = s["evaluations"][-1] if s["evaluations"] else None
    print(
        f"trained {s['name']} seed {s['seed']}: {s['total_timesteps']} steps in {s['wall_s']} s"
        f" ({s['machine']}); model {s['model']}"
    )
    if last:
        print(
            f"success on the eval suite {last['success_rate']:.3f} "
            f"[{last['ci_low']:.3f}, {last['ci_high']:.3f}], fuzzy {last['fuzzy_success_rate']:.3f}"
        )
    return 0


def run_rllib(args: argparse.Namespace) -> int:
    """``truck-env train --backend rllib`` (the ray extra)."""
    if getattr(args, "trained_agent", None):
        raise ValueError("--trained-agent: SB3 model zips only, not with the rllib backend")
    from truck_env.integrations.rllib_env import ensure_ray
    from truck_env.training.rllib_train import train_rllib

    cfg = load_rllib_config(args.config)
    ensure_ray(getattr(args, "address", None))
    s = train_rllib(
        cfg,
        seed=args.seed,
        total_timesteps=args.timesteps,
        out=args.out,
        verbose=args.verbose,
    )
    print(
        f"trained {s['name']} (rllib) seed {s['seed']}: {s['total_timesteps']} steps, "
        f"{s['iterations']} iterations in {s['wall_s']} s ({s['machine']}); "
        f"checkpoint {s['checkpoint']}"
    )
    e = s["evaluation"]
    if e:
        lo, hi = e["success_ci95"]
        print(
            f"success on the eval suite {e['success_rate']:.3f} [{lo:.3f}, {hi:.3f}], "
            f"fuzzy {e['fuzzy_success_rate']:.3f}"
        )
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train an SB3 agent from a config in baselines/configs/")
    p.add_argument("config", help="a TOML config, e.g. baselines/configs/ppo_setpoint_paper.toml")
    p.add_argument("--seed", type=int, help="override the config's seed")
    p.add_argument("--timesteps", type=int, help="override the config's total_timesteps")
    p.add_argument("--out", help="run directory (runs/<config>-s<seed>)")
    p.add_argument("--tensorboard", metavar="DIR", help="TensorBoard log directory")
    p.add_argument("--eval-every", type=int, help="override [eval] every (timesteps; 0 = end only)")
    p.add_argument(
        "-i",
        "--trained-agent",
        metavar="ZIP",
        help="start from this SB3 model's parameters (same algorithm and network; overrides "
        "the config's init), as the RL Zoo's --trained-agent",
    )
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--verbose", type=int, default=0)
    p.add_argument(
        "--backend",
        choices=("sb3", "rllib"),
        help="sb3 or rllib (ray extra); default: the config's backend key, else sb3",
    )
    p.add_argument("--address", help="rllib: join a running Ray cluster (auto, ray://...)")
    p.set_defaults(func=run)
