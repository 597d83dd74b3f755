"""Tianshou: a short PPO run with its high-level API on the registered env id."""

from tianshou.highlevel.config import OnPolicyTrainingConfig
from tianshou.highlevel.env import EnvFactoryRegistered, VectorEnvType
from tianshou.highlevel.experiment import ExperimentConfig, PPOExperimentBuilder

from truck_env.config import ENV_ID


def test_short_ppo():
    experiment = PPOExperimentBuilder(
        EnvFactoryRegistered(task=ENV_ID, venv_type=VectorEnvType.DUMMY, max_episode_steps=50),
        ExperimentConfig(persistence_enabled=False, watch=False, device="cpu", seed=0),
        OnPolicyTrainingConfig(
            max_epochs=1,
            epoch_num_steps=400,
            num_training_envs=2,
            num_test_envs=1,
            collection_step_num_env_steps=200,
            test_step_num_episodes=2,
            batch_size=64,
            update_step_num_repetitions=1,
        ),
    ).build()
    result = experiment.run()
    stats = result.trainer_result
    assert stats is not None and stats.update_step > 0
    assert stats.train_step >= 400
