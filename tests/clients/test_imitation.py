"""imitation: roll out the fuzzy cascade with ``rollout.rollout`` (which calls a policy
function as ``(obs, states, episode_starts)``), then behaviour cloning (BC) from it."""

import gymnasium as gym
import numpy as np
from imitation.algorithms import bc
from imitation.data import rollout
from imitation.data.wrappers import RolloutInfoWrapper
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from truck_env.config import ENV_ID
from truck_env.policies import CascadedFuzzyPolicy


def test_bc_from_the_cascade():
    rng = np.random.default_rng(0)
    venv = DummyVecEnv([lambda: RolloutInfoWrapper(gym.make(ENV_ID, max_episode_steps=300))] * 2)
    venv.seed(0)
    expert = CascadedFuzzyPolicy()
    trajs = rollout.rollout(expert, venv, rollout.make_sample_until(min_episodes=4), rng=rng)
    transitions = rollout.flatten_trajectories(trajs)
    assert len(transitions) >= 300 and transitions.acts.shape[1:] == (1,)
    # The labels are the cascade's own actions.
    assert np.allclose(transitions.acts, expert(transitions.obs), atol=1e-6)
    trainer = bc.BC(
        observation_space=venv.observation_space,
        action_space=venv.action_space,
        demonstrations=transitions,
        rng=rng,
    )
    trainer.train(n_epochs=2)
    rewards, lengths = evaluate_policy(trainer.policy, venv, n_eval_episodes=2,
                                       return_episode_rewards=True)  # fmt: skip
    assert len(rewards) == 2 and all(np.isfinite(rewards))
