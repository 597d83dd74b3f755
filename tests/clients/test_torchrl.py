"""TorchRL: ``GymEnv`` on the single and the vector env, ``check_env_specs``, a collector.
TorchRL's info readers need every info value to have a dtype and be numeric, hence
``outcome_name=False`` (``outcome_code`` says the outcome)."""

import gymnasium as gym
import torch
from torchrl.collectors import Collector
from torchrl.envs import GymEnv, GymWrapper, check_env_specs

from truck_env.config import ENV_ID

KW = dict(outcome_name=False, max_episode_steps=40)


def _check_infos(td, ended_outcomes=True):
    nxt = td["next"]
    for key in ("x", "y", "alpha", "beta", "steps", "outcome_code", "is_success"):
        assert key in nxt.keys(), key
    assert nxt["outcome_code"].dtype == torch.uint8 and nxt["is_success"].dtype == torch.bool
    done = nxt["done"].squeeze(-1)
    assert done.any()  # episodes of 40 steps at most ended within the rollout
    assert (nxt["outcome_code"][~done] == 0).all()
    if ended_outcomes:  # the ended episodes' infos (TorchRL swaps SAME_STEP's final_info in)
        assert (nxt["outcome_code"][done] > 0).all() and (nxt["steps"][done] > 0).all()


def test_gym_env_single_with_auto_registered_infos():
    env = GymEnv(ENV_ID, **KW).auto_register_info_dict()
    check_env_specs(env)
    td = env.rollout(300, break_when_any_done=False)
    assert td.batch_size == torch.Size([300])
    _check_infos(td)


def test_gym_env_num_envs():
    # num_envs: an AsyncVectorEnv whose spawned workers make the env by its id; the
    # "module:id" form (Gymnasium's) imports truck_env there first.
    env = GymEnv(f"truck_env:{ENV_ID}", num_envs=4, **KW)
    check_env_specs(env)
    td = env.rollout(100, break_when_any_done=False)
    assert td.batch_size == torch.Size([4, 100])
    # Here TorchRL's NEXT_STEP handling gives the new episode's (reset) info at a done step.
    _check_infos(td, ended_outcomes=False)


def test_gym_wrapper_over_make_vec_same_step():
    venv = gym.make_vec(ENV_ID, 4, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **KW)
    env = GymWrapper(venv)
    check_env_specs(env)
    td = env.rollout(100, break_when_any_done=False)
    assert td.batch_size == torch.Size([4, 100])
    _check_infos(td)


def test_collector():
    env = GymEnv(ENV_ID, **KW).auto_register_info_dict()
    collector = Collector(env, policy=None, frames_per_batch=100, total_frames=300)
    frames = 0
    for batch in collector:
        assert batch["next", "observation"].shape[-1] == 4
        frames += batch.numel()
    collector.shutdown()
    assert frames == 300
