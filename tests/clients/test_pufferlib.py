"""PufferLib: its Gymnasium emulation (``pufferlib.emulation.GymnasiumPufferEnv``), which
flattens the spaces into PufferLib's arrays and keeps the env's infos."""

import gymnasium as gym
import numpy as np

from truck_env.config import ENV_ID


def test_gymnasium_emulation():
    # Imported here, in the test's own directory: importing pufferlib puts a symlink named
    # "resources" into the working directory.
    import pufferlib.emulation

    env = pufferlib.emulation.GymnasiumPufferEnv(
        env_creator=lambda: gym.make(ENV_ID, max_episode_steps=30)
    )
    obs, info = env.reset(seed=0)
    # One agent: PufferLib's arrays have a leading agent axis.
    assert obs.shape == (1, 4) and env.single_observation_space.shape == (4,)
    ends = 0
    for _ in range(300):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs.shape == (1, 4) and np.isfinite(reward)
        if terminated or truncated:
            ends += 1
            assert info["outcome"] != "running" and info["steps"] <= 30
            obs, info = env.reset()
    assert ends >= 9
    env.close()
