"""The training VecEnv of an ``[env]`` table (``make_vec_env``, as SB3's ``env_util``): the
batched adapter (``start_mix``'s boxes side by side), ``VecMonitor`` and the reward scale."""

from __future__ import annotations

from typing import Any

import numpy as np

from truck_env.training.schema import check_start_mix


def make_vec_env(env_cfg: dict[str, Any], seed: int, reward_scale: float = 1.0):
    from stable_baselines3.common.vec_env import VecMonitor

    from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

    if env_cfg.get("start_mix"):
        mix, n_main = check_start_mix(env_cfg, "make_vec_env", "SB3")
        env_cfg = {k: v for k, v in env_cfg.items() if k != "start_mix"}
        venv = _concat(
            [TruckTrailerVecEnv(**{**env_cfg, "num_envs": n_main})]
            + [TruckTrailerVecEnv(**{**env_cfg, "num_envs": m["envs"], "start": m["start"]})
               for m in mix]
        )  # fmt: skip
    else:
        venv = TruckTrailerVecEnv(**{k: v for k, v in env_cfg.items() if k != "start_mix"})
    venv.seed(seed)
    venv = VecMonitor(venv)  # episode returns of the env's own reward
    if reward_scale != 1.0:
        venv = _scaled(venv, reward_scale)
    return venv


def _concat(venvs):
    """The sub-envs of several VecEnvs as one (in order); ``seed(s)`` seeds them s, s + n0, ..."""
    from stable_baselines3.common.vec_env import VecEnv

    class ConcatVecEnv(VecEnv):
        def __init__(self, venvs):
            self.venvs = venvs
            self.sizes = [v.num_envs for v in venvs]
            self.starts = np.cumsum([0] + self.sizes[:-1]).tolist()
            super().__init__(sum(self.sizes), venvs[0].observation_space, venvs[0].action_space)

        def seed(self, seed=None):
            for v, s0 in zip(self.venvs, self.starts, strict=True):
                v.seed(None if seed is None else seed + s0)
            return [None] * self.num_envs

        def reset(self):
            obs = np.concatenate([v.reset() for v in self.venvs])
            self.reset_infos = [i for v in self.venvs for i in v.reset_infos]
            return obs

        def step_async(self, actions):
            for v, s0, n in zip(self.venvs, self.starts, self.sizes, strict=True):
                v.step_async(actions[s0 : s0 + n])

        def step_wait(self):
            outs = [v.step_wait() for v in self.venvs]
            self.reset_infos = [i for v in self.venvs for i in v.reset_infos]
            return (
                np.concatenate([o[0] for o in outs]),
                np.concatenate([o[1] for o in outs]),
                np.concatenate([o[2] for o in outs]),
                [i for o in outs for i in o[3]],
            )

        def close(self):
            for v in self.venvs:
                v.close()

        def _split(self, indices):
            idx = range(self.num_envs) if indices is None else (
                [indices] if isinstance(indices, int) else list(indices))  # fmt: skip
            out = []
            for v, s0, n in zip(self.venvs, self.starts, self.sizes, strict=True):
                own = [i - s0 for i in idx if s0 <= i < s0 + n]
                if own:
                    out.append((v, own))
            return out

        def get_attr(self, name, indices=None):
            return [x for v, own in self._split(indices) for x in v.get_attr(name, own)]

        def set_attr(self, name, value, indices=None):
            for v, own in self._split(indices):
                v.set_attr(name, value, own)

        def env_method(self, name, *args, indices=None, **kwargs):
            return [x for v, own in self._split(indices)
                    for x in v.env_method(name, *args, indices=own, **kwargs)]  # fmt: skip

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [x for v, own in self._split(indices)
                    for x in v.env_is_wrapped(wrapper_class, own)]  # fmt: skip

    return ConcatVecEnv(venvs)


def _scaled(venv, scale: float):
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ScaleReward(VecEnvWrapper):
        """Rewards times a fixed factor; observations, dones and infos untouched."""

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            return obs, rewards * np.float32(scale), dones, infos

    return ScaleReward(venv)
