"""Record episodes of the fuzzy cascade or of the reference planner as an offline-RL dataset,
in Minari's episode layout, without needing the minari package.

Each episode is stored as Minari stores it: ``observations`` (T + 1 rows: the reset's and every
step's), ``actions``, ``rewards``, ``terminations`` and ``truncations`` (T rows each), and the
``infos`` the env returned (here the outcome and the raw state). Episodes go to one ``.npz``
(``episode_<i>/<field>``) with a ``metadata.json`` beside it (the env id and arguments, the
policy, the episode and step counts, the seeds), so each episode can be replayed exactly:
``env.reset(seed=seed_i)`` gives its first observation again.

    python examples/record_dataset.py --policy fuzzy --episodes 100
    python examples/record_dataset.py --policy planner --episodes 20
    python examples/record_dataset.py --quick          # 3 fuzzy episodes (what CI runs)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import truck_env
from truck_env.policies import FLCTPolicy, PlannerPolicy


def record(env: gym.Env, policy, seed: int) -> dict[str, np.ndarray]:
    obs, info = env.reset(seed=seed)
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    states = [[info["x"], info["y"], info["alpha"], info["beta"]]]
    while True:
        action, _ = policy.predict(obs[None, :])
        action = np.asarray(action, np.float32).reshape(1)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        terms.append(terminated)
        truncs.append(truncated)
        states.append([info["x"], info["y"], info["alpha"], info["beta"]])
        if terminated or truncated:
            break
    return {
        "observations": np.asarray(observations, np.float32),
        "actions": np.asarray(actions, np.float32),
        "rewards": np.asarray(rewards, np.float64),
        "terminations": np.asarray(terms, bool),
        "truncations": np.asarray(truncs, bool),
        "infos/state": np.asarray(states, np.float64),
        "infos/outcome": np.asarray(info["outcome"]),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", choices=("fuzzy", "planner"), default="fuzzy")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    p.add_argument("--quick", action="store_true", help="3 episodes (CI)")
    p.add_argument("--out", default="out/dataset", help="output directory")
    args = p.parse_args(argv)
    episodes = 3 if args.quick else args.episodes

    if args.policy == "fuzzy":  # FLC_T's setpoint, the env's FLC_C steering: the paper's cascade
        kwargs = {"action_mode": "setpoint"}
        policy = FLCTPolicy()
    else:  # the planner plans for the task the env runs
        kwargs = {"action_mode": "steer"}
        policy = PlannerPolicy("steer", dynamics="paper", max_episode_steps=1000)
    env = gym.make(truck_env.ENV_ID, **kwargs)
    data, outcomes, steps = {}, [], 0
    for i in range(episodes):
        if hasattr(policy, "reset"):
            policy.reset()
        ep = record(env, policy, args.seed + i)
        data.update({f"episode_{i}/{k}": v for k, v in ep.items()})
        outcomes.append(str(ep["infos/outcome"]))
        steps += len(ep["actions"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / "episodes.npz", **data)
    meta = {
        "dataset_id": f"truck_env/{args.policy}-v0",
        "env_id": truck_env.ENV_ID,
        "env_kwargs": kwargs,
        "policy": args.policy,
        "total_episodes": episodes,
        "total_steps": steps,
        "episode_seeds": [args.seed + i for i in range(episodes)],
        "observation_space": str(env.observation_space),
        "action_space": str(env.action_space),
        "truck_env_version": truck_env.__version__,
    }
    (out / "metadata.json").write_text(json.dumps(meta, indent=1) + "\n")
    print(f"{episodes} episodes, {steps} steps: " + ", ".join(
        f"{o} {outcomes.count(o)}" for o in sorted(set(outcomes))))  # fmt: skip
    print(f"wrote {out / 'episodes.npz'} and {out / 'metadata.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
