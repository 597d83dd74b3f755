"""skrl: ``wrap_env`` on the single env and on the vector env, stepped as skrl's trainers
step it (torch tensors in and out)."""

import gymnasium as gym
import torch
from skrl.envs.wrappers.torch import wrap_env

from truck_env.config import ENV_ID


def _run(env, n):
    assert env.num_envs == n
    assert env.observation_space.shape == (4,) and env.action_space.shape == (1,)
    obs, info = env.reset()
    assert obs.shape == (n, 4)
    ends = 0
    for _ in range(300 // n):
        actions = torch.rand((n, 1)) * 2 - 1
        obs, reward, terminated, truncated, info = env.step(actions)
        assert obs.shape == (n, 4) and reward.shape == (n, 1)
        done = terminated | truncated
        ends += int(done.sum())
        if n == 1 and done.any():  # as skrl's trainers do: a single env is reset by hand
            obs, info = env.reset()
    env.close()
    return ends


def test_wrap_env_single():
    assert _run(wrap_env(gym.make(ENV_ID, max_episode_steps=30)), 1) >= 5


def test_wrap_env_vector():
    assert _run(wrap_env(gym.make_vec(ENV_ID, 4, max_episode_steps=30)), 4) >= 5
