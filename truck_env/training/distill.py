"""``algo = "DAgger"``: the reference planner distilled into an SB3 ``MlpPolicy`` by behaviour
cloning, then DAgger (Ross, Gordon and Bagnell, 2011).

Iteration 0 rolls the planner (``truck_env.policies.PlannerPolicy``) out on training starts and
records its actions: behaviour cloning. Every later iteration rolls the current student out
(its deterministic action) and, at each step, labels a random ``label_frac`` of the rows with
a fresh planner search from the observed state (``reset()`` first, so the label is a function
of the state alone: a plan rarely survives the student's deviation); the pairs join the data
and the actor's mean is refitted (a warm start). With ``coach = true`` a label is instead
coached (He, Daume and Eisner, 2012; ``PlannerPolicy.coach``): the first action of the guidance
law nearest the student's own action among those whose rollout docks from the state (with a
margin of at least ``coach_margin``), else the full plan's. Each iteration's student is
evaluated on the config's ``[eval]`` suites (seed 12345, as every SB3 run is) and the best, by
their mean, is ``best_model.zip``.

The budget, in env steps: ``bc_timesteps`` for behaviour cloning (the planner's steps are
cheap), ``dagger_timesteps`` for each DAgger iteration (each labelled step is a planner
search), taken by ``num_envs`` envs (a ``random_fraction`` of them from the default start box,
the others from ``[env] start``), then ``finetune_timesteps`` of PPO from the best iterate
(``finetune``: PPO's hyperparameters; the value net is first fitted to the student's returns,
so the first updates do not start from a random critic; evaluated every ``[eval] every``
steps, and a checkpoint is the run's agent only if it beats every iterate). ``total_timesteps``
is their sum (checked). Env seeds are ``1_000_000 + 100_000 * seed + 1_000 * iteration`` and
up, far from every suite's seed.

The model is a PPO ``MlpPolicy`` whose actor is fitted (its value net is not trained, and
``log_std`` is set low): ``PPO.load(path)`` alone loads it and ``predict(obs,
deterministic=True)`` acts on the plain env's observations. The loss is a squared error on the
mean that does not punish overshoot past a saturated label (the env clips the action).
"""

from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.training.schema import budget_of, check_budget, dagger_hyperparams

SEED_BASE = 1_000_000


def _scaled(hp: dict[str, Any], total: int) -> dict[str, Any]:
    """``hp`` with its budget's parts scaled to ``total`` env steps (``--timesteps``)."""
    f = total / max(1, budget_of(hp))
    out = dict(hp)
    out["bc_timesteps"] = max(1, round(hp["bc_timesteps"] * f))
    out["dagger_timesteps"] = round(hp["dagger_timesteps"] * f)
    out["finetune_timesteps"] = round(hp["finetune_timesteps"] * f)
    return out


def _mean(policy, obs):
    """The Gaussian actor's mean (the deterministic action before clipping)."""
    latent = policy.mlp_extractor.forward_actor(policy.extract_features(obs))
    return policy.action_net(latent)


def _student(model):
    import torch

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            mean = _mean(model.policy, torch.as_tensor(obs, dtype=torch.float32))
        return np.clip(mean.numpy(), -1.0, 1.0)

    return act


def _envs(env_cfg: dict[str, Any], hp: dict[str, Any]) -> list[tuple[dict[str, Any], int]]:
    """(env kwargs, rows) of the two start boxes: ``[env] start`` and the default one."""
    n = int(env_cfg.get("num_envs", 16))
    n_random = int(round(n * hp["random_fraction"]))
    base = {k: v for k, v in env_cfg.items() if k not in ("num_envs", "start")}
    parts = [({**base, "start": env_cfg.get("start", "random")}, n - n_random)]
    parts.append(({**base, "start": "random"}, n_random))
    return [(kw, rows) for kw, rows in parts if rows > 0]


def collect(env_cfg, hp, planner, student, steps: int, seed: int, iteration: int, rng):
    """One iteration's pairs (observations, planner actions) from ``steps`` steps of every
    row, and the acting policy's (docked, episodes). ``student=None``: the planner acts and
    every observation is labelled (it follows its plans, so this is cheap); else the student
    acts and a random ``label_frac`` of the rows is labelled each step by a fresh search (or a
    coached label, ``coach``)."""
    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

    obs_all, act_all = [], []
    docked = episodes = 0
    for k, (kw, n) in enumerate(_envs(env_cfg, hp)):
        env = TruckTrailerVecEnv(num_envs=n, **kw)
        env.seed(SEED_BASE + seed * 100_000 + iteration * 1_000 + k * 500)
        obs = env.reset()
        planner.reset()
        for _ in range(steps):
            if student is None:
                action, _ = planner.predict(obs)
                obs_all.append(obs.copy())
                act_all.append(np.reshape(action, (n, -1)).copy())
            else:
                rows = np.flatnonzero(rng.random(n) < hp["label_frac"])
                action = student(obs)
                if len(rows) and hp["coach"]:
                    label, _ = planner.coach(obs[rows], action[rows], hp["coach_margin"])
                elif len(rows):
                    planner.reset()
                    label, _ = planner.predict(obs[rows])
                if len(rows):
                    obs_all.append(obs[rows].copy())
                    act_all.append(np.reshape(label, (len(rows), -1)).copy())
            obs, _, dones, infos = env.step(np.asarray(action, dtype=np.float32).reshape(n, 1))
            for i in np.flatnonzero(dones):
                episodes += 1
                docked += bool(infos[i].get("is_success", False))
        env.close()
    if not obs_all:
        return np.zeros((0, 4), np.float32), np.zeros((0, 1), np.float32), (docked, episodes)
    return np.concatenate(obs_all), np.concatenate(act_all), (docked, episodes)


def fit(model, data: list[tuple[np.ndarray, np.ndarray]], hp: dict[str, Any], rng) -> float:
    """``fit_steps`` Adam steps on minibatches of the behaviour-cloning pairs (``data[0]``)
    and, for a ``dagger_weight`` share of each minibatch, of the DAgger pairs (``data[1:]``:
    few, but the states the student reaches). Returns the last 100 steps' mean loss."""
    import torch

    policy = model.policy
    params = list(policy.mlp_extractor.policy_net.parameters())
    params += list(policy.action_net.parameters())
    opt = torch.optim.Adam(params, lr=hp["learning_rate"])
    steps = hp["fit_steps"]
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0 - 0.9 * s / steps)
    parts = [data[0]]
    dagger = [d for d in data[1:] if len(d[0])]
    if dagger:
        parts.append(tuple(np.concatenate(d) for d in zip(*dagger, strict=True)))
    tensors = [tuple(torch.as_tensor(a, dtype=torch.float32) for a in p) for p in parts]
    n_dagger = int(round(hp["batch_size"] * hp["dagger_weight"])) if dagger else 0
    sizes = [hp["batch_size"] - n_dagger, n_dagger]
    losses = []
    for _ in range(steps):
        xs, ys = [], []
        for (x, y), size in zip(tensors, sizes, strict=False):
            idx = torch.as_tensor(rng.integers(0, len(x), size))
            xs.append(x[idx])
            ys.append(y[idx])
        x, y = torch.cat(xs), torch.cat(ys)
        err = _mean(policy, x) - y
        # Overshoot beyond a saturated label is free: the env clips the action.
        err = torch.where(((y >= 1.0) & (err > 0)) | ((y <= -1.0) & (err < 0)), 0.0, err)
        loss = (err**2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
    return float(np.mean(losses[-100:]))


def pretrain_value(model, env_cfg: dict[str, Any], n: int, gamma: float, seed: int) -> float:
    """Fits the value net to the student's discounted returns from 2000 deterministic steps
    of ``n`` envs (the rows' unfinished last episodes left out), so that a PPO fine-tune does
    not start from a random critic. Returns the last 100 Adam steps' mean loss."""
    import torch

    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

    steps = 2000
    env = TruckTrailerVecEnv(**{**env_cfg, "num_envs": n})
    env.seed(SEED_BASE + seed * 100_000 + 80_000)
    obs = env.reset()
    student = _student(model)
    obs_buf = np.zeros((steps, n, 4), dtype=np.float32)
    rew = np.zeros((steps, n))
    done = np.zeros((steps, n), dtype=bool)
    for t in range(steps):
        obs_buf[t] = obs
        obs, rew[t], done[t], _ = env.step(student(obs).reshape(n, 1))
    env.close()
    ret = np.zeros((steps, n))
    valid = np.zeros((steps, n), dtype=bool)
    g, seen_end = np.zeros(n), np.zeros(n, dtype=bool)
    for t in reversed(range(steps)):
        g = rew[t] + gamma * g * ~done[t]
        seen_end |= done[t]
        ret[t], valid[t] = g, seen_end
    x = torch.as_tensor(obs_buf[valid])
    y = torch.as_tensor(ret[valid], dtype=torch.float32)
    policy = model.policy
    params = list(policy.mlp_extractor.value_net.parameters()) + list(policy.value_net.parameters())
    opt = torch.optim.Adam(params, lr=1e-3)
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(3000):
        idx = torch.as_tensor(rng.integers(0, len(x), 512))
        latent = policy.mlp_extractor.forward_critic(policy.extract_features(x[idx]))
        loss = ((policy.value_net(latent).squeeze(-1) - y[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return float(np.mean(losses[-100:]))


def _finetune(model, env_cfg, hp, seed, run_dir, suite_eval, ev, best, t0, rows, taken, verbose):
    """PPO from ``model``'s actor (and a critic fitted to its returns), evaluated as SB3 runs
    are; its checkpoints become ``best_model.zip`` only above ``best`` (the best iterate's
    score). Appends the evaluations to ``rows`` (timesteps counted from the run's start)."""
    import torch
    from stable_baselines3 import PPO

    from truck_env.training.callbacks import eval_callback
    from truck_env.training.env_util import make_vec_env
    from truck_env.training.hyperparams import algo_kwargs

    ppo_kw, _ = algo_kwargs(copy.deepcopy(hp["finetune"]))
    n = hp["finetune_envs"]
    pretrain_value(model, env_cfg, n, float(ppo_kw.get("gamma", 0.99)), seed)
    venv = make_vec_env({**env_cfg, "num_envs": n}, SEED_BASE + seed * 100_000 + 90_000)
    ft = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=verbose,
             policy_kwargs=model.policy_kwargs, **ppo_kw)  # fmt: skip
    ft.policy.load_state_dict(model.policy.state_dict())
    with torch.no_grad():
        ft.policy.log_std.fill_(hp["finetune_log_std"])
    every = int(ev.get("every", 0))
    cb, evalcb = eval_callback(run_dir, suite_eval, every, n, t0)
    evalcb.best = best
    ft.learn(total_timesteps=hp["finetune_timesteps"], callback=cb)
    venv.close()
    for r in evalcb.rows:
        rows.append({**r, "timesteps": taken + r["timesteps"], "iteration": "ppo",
                     "actor": "student"})  # fmt: skip
    return ft


def train_dagger(
    config: dict[str, Any],
    *,
    seed: int | None = None,
    total_timesteps: int | None = None,
    out: str | os.PathLike[str] | None = None,
    verbose: int = 0,
) -> dict[str, Any]:
    """Trains one DAgger configuration; returns the run summary (the keys of
    ``training.sb3_train.train``'s) written to ``train.json``. A mode without a planner (not
    ``steer`` or ``setpoint``) is refused by ``PlannerPolicy``."""
    import torch
    from stable_baselines3 import PPO

    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv
    from truck_env.policies import PlannerPolicy
    from truck_env.training.callbacks import SuiteEval, write_rows, write_summary

    seed = int(config["seed"] if seed is None else seed)
    run_dir = Path(out or f"runs/{config['name']}-s{seed}")
    run_dir.mkdir(parents=True, exist_ok=True)
    env_cfg = dict(config["env"])
    env_cfg.setdefault("num_envs", 16)
    mode = env_cfg.get("action_mode", "setpoint")
    hp = dagger_hyperparams(config.get("hyperparams", {}), config.get("name", "config"))
    if total_timesteps is None:
        check_budget(int(config["total_timesteps"]), hp, config.get("name", "config"))
    else:
        hp = _scaled(hp, int(total_timesteps))
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    planner = PlannerPolicy(
        mode,
        dynamics=env_cfg.get("dynamics", "paper"),
        tolerance=env_cfg.get("tolerance", "standard"),
        tol_x=env_cfg.get("tol_x"),
        tol_alpha=env_cfg.get("tol_alpha"),
        max_episode_steps=env_cfg.get("max_episode_steps"),
        budget=hp["planner_budget"],
    )
    probe = TruckTrailerVecEnv(**{**env_cfg, "num_envs": 1})
    model = PPO("MlpPolicy", probe, seed=seed, device="cpu", policy_kwargs=hp["policy_kwargs"])
    probe.close()
    with torch.no_grad():
        model.policy.log_std.fill_(hp["log_std"])
    ev = config.get("eval", {})
    suite_eval = SuiteEval(env_cfg, ev) if ev else None
    n_envs = env_cfg["num_envs"]
    rows: list[dict[str, Any]] = []
    data: list[tuple[np.ndarray, np.ndarray]] = []
    best, taken = -1.0, 0
    t0 = time.perf_counter()
    for it in range(hp["iterations"]):
        student = None if it == 0 else _student(model)
        part = hp["bc_timesteps"] if it == 0 else hp["dagger_timesteps"]
        steps = max(1, round(part / n_envs)) if it == 0 or part else 0
        obs, act, (docked, episodes) = collect(env_cfg, hp, planner, student, steps, seed, it, rng)
        taken += steps * n_envs
        data.append((obs, act))
        loss = fit(model, data, hp, rng)
        row = {
            "timesteps": taken,
            "wall_s": round(time.perf_counter() - t0, 2),
            "iteration": it,
            "actor": "planner" if it == 0 else "student",
            "rollout_success": docked / max(1, episodes),
            "samples": int(sum(len(o) for o, _ in data)),
            "loss": loss,
        }
        if suite_eval is not None:
            ev_row, _, score = suite_eval.row(model, taken, t0)
            row.update(ev_row)
            if score > best:
                best = score
                model.save(run_dir / "best_model.zip")
        rows.append(row)
        if verbose:
            print(json.dumps(row), flush=True)
    if hp["finetune_timesteps"] > 0:
        if (run_dir / "best_model.zip").is_file():  # from the best iterate
            model = PPO.load(run_dir / "best_model.zip", device="cpu")
        model = _finetune(model, env_cfg, hp, seed, run_dir, suite_eval, ev, best, t0, rows,
                          taken, verbose)  # fmt: skip
        taken += int(model.num_timesteps)  # PPO rounds up to whole rollouts
    wall = time.perf_counter() - t0
    model.save(run_dir / "model.zip")
    if rows:
        write_rows(run_dir / "evaluations.csv", rows)
    return write_summary(config, seed, taken, wall, rows, suite_eval, run_dir)
