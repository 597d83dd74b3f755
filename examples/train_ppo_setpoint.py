"""Train PPO in setpoint mode against the fuzzy cascade, then compare the two on the same cases.

In setpoint mode the env runs the paper's inner controller FLC_C, so the agent learns only the
hitch-angle setpoint, as FLC_T does: the comparison is on equal terms. The report pairs the
agent with the cascade case by case (McNemar's exact test).

    python examples/train_ppo_setpoint.py                # 300k steps, 2000 random cases
    python examples/train_ppo_setpoint.py --quick        # 2048 steps (what CI runs)

Needs the sb3 extra: pip install 'truck-env[sb3]'.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="a short run (CI)")
    p.add_argument("--timesteps", type=int, help="training steps (300000; --quick 2048)")
    p.add_argument("--episodes", type=int, help="random cases to compare on (2000; --quick 50)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/train_ppo_setpoint", help="where the model goes")
    args = p.parse_args(argv)
    steps = args.timesteps or (2048 if args.quick else 300_000)
    episodes = args.episodes or (50 if args.quick else 2000)

    from stable_baselines3 import PPO

    from truck_env import TruckTrailerVecEnv
    from truck_env.benchmark import evaluate, make_suite, resolve_policies, sb3_policy
    from truck_env.reporting import format_table

    venv = TruckTrailerVecEnv(num_envs=16, action_mode="setpoint", start="hard")
    n_steps = 128 if args.quick else 256  # a rollout of 16 envs x n_steps per update
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=1024, gamma=0.995,
                seed=args.seed, verbose=0)  # fmt: skip
    model.learn(steps)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "ppo_setpoint.zip")

    agent = sb3_policy(model, mode="setpoint", name="ppo")
    policies = [*resolve_policies(["fuzzy"]), agent]  # the cascade first: the reference
    for suite in (make_suite("grid"), make_suite("random", episodes=episodes, seed=0)):
        print(format_table(evaluate(policies, suite, progress=False)))
    print(f"model: {out / 'ppo_setpoint.zip'} ({steps} steps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
