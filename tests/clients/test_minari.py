"""Minari: ``DataCollector(record_infos=True)`` records every step's info (the same keys at
every step is what it needs), then the dataset is created, loaded and its env recovered."""

import gymnasium as gym
import minari
import numpy as np
from minari import DataCollector

from truck_env.config import ENV_ID


def test_record_infos_create_load_and_recover():
    env = DataCollector(gym.make(ENV_ID, max_episode_steps=40), record_infos=True)
    env.reset(seed=0)
    episodes = 0
    for _ in range(300):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            episodes += 1
            env.reset()
    dataset = env.create_dataset(
        dataset_id="truck_env/random-v0", algorithm_name="random", author="truck-env tests"
    )
    # The episodes that ended, and the one still running when the dataset was made.
    assert dataset.total_episodes == episodes + 1 and episodes >= 7
    loaded = minari.load_dataset("truck_env/random-v0")
    assert loaded.total_episodes == episodes + 1 and loaded.total_steps == 300
    for ep in loaded.iterate_episodes():
        n = len(ep.actions)
        assert ep.observations.shape == (n + 1, 4)
        infos = ep.infos
        assert infos["steps"].tolist() == list(range(n + 1))  # reset's info included
        assert infos["outcome_code"][:-1].tolist() == [0] * n
        assert not infos["is_success"][:-1].any()
        assert bool(infos["is_success"][-1]) == (infos["outcome_code"][-1] == 1)
    env2 = loaded.recover_environment()
    assert env2.spec.id == ENV_ID
    obs, _ = env2.reset(seed=0)
    assert obs.shape == (4,) and np.all(np.abs(obs) <= 1)
