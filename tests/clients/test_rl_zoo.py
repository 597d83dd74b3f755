"""The RL Zoo: ``rl_zoo3.train`` a few hundred steps of PPO with hyperparameters from a file
of our own, then ``rl_zoo3.enjoy`` the saved model."""

import subprocess
import sys
from pathlib import Path

from truck_env.config import ENV_ID

HYPERPARAMS = f"""
{ENV_ID}:
  n_timesteps: 512
  policy: MlpPolicy
  n_envs: 2
  n_steps: 128
  batch_size: 64
  n_epochs: 1
  env_wrapper: []
"""


def _zoo(*args):
    out = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out.stdout + out.stderr


def test_train_and_enjoy(tmp_path):
    conf = tmp_path / "truck.yml"
    conf.write_text(HYPERPARAMS)
    common = ["--algo", "ppo", "--env", ENV_ID, "--gym-packages", "truck_env", "-f", "logs"]
    _zoo("rl_zoo3.train", *common, "--conf-file", str(conf), "--seed", "0",
         "--env-kwargs", "max_episode_steps:50", "--eval-freq", "-1")  # fmt: skip
    models = list(Path("logs/ppo").glob("*_1/*.zip"))
    assert models, list(Path("logs").rglob("*"))
    log = _zoo("rl_zoo3.enjoy", *common, "-n", "300", "--no-render", "--exp-id", "1",
               "--env-kwargs", "max_episode_steps:50")  # fmt: skip
    assert "Atari" not in log and "Traceback" not in log
