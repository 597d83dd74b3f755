"""``[hyperparams]`` of an SB3 config as the algorithm's constructor arguments
(``algo_kwargs``): RL Zoo schedule strings, action noise, the mirrored replay buffer and the
reward scale (shared by ``training.sb3_train`` and ``training.distill``'s PPO fine-tune)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Keys of ``[hyperparams]`` that are not the algorithm's constructor arguments (RL Zoo
#: style): ``reward_scale`` multiplies every reward the agent learns from (a fixed factor, no
#: running statistics, so the saved model acts on the plain env); ``noise_type`` ("normal" or
#: "ornstein-uhlenbeck") and ``noise_std`` make TD3's (or SAC's) ``action_noise``; for OU,
#: ``noise_theta`` (default 0.1) is the per-step pull to zero (correlation time 1 / theta
#: steps) and ``noise_std`` the stationary standard deviation. ``mirror = true`` (SAC, TD3):
#: every sampled minibatch row is, with probability 1/2, replaced by its mirror image (x,
#: alpha, beta and the action negated, y and the rewards kept), which the env's dynamics,
#: rewards and inner loops map exactly onto each other; see ``mirrored_buffer``.
#: ``odd_actor = true`` (SAC, TD3, PPO): the actor odd in that mirror by construction
#: (``training.symmetric``).
EXTRA_HYPERPARAMS = (
    "reward_scale", "noise_type", "noise_std", "noise_theta", "mirror", "odd_actor",
)  # fmt: skip

#: The mirror x -> -x, alpha -> -alpha, beta -> -beta on the observation (x, y, alpha, beta).
MIRROR = (-1.0, 1.0, -1.0, -1.0)


def mirror_obs(obs):
    """``obs * MIRROR`` on a torch tensor of observations (last axis), column by column (a
    slice, negated where MIRROR is -1): exact, and traced by ONNX export as slices, negations
    and a concat, with no tensor constant. The mirrored replay buffer and the odd actors
    (``training.symmetric``) share it."""
    import torch

    cols = [obs[..., i : i + 1] if s > 0 else -obs[..., i : i + 1] for i, s in enumerate(MIRROR)]
    return torch.cat(cols, dim=-1)


def mirrored_buffer(n_steps: int):
    """A replay buffer class (SB3's ``NStepReplayBuffer`` if ``n_steps > 1``, else
    ``ReplayBuffer``) whose samples are mirrored row by row with probability 1/2: the agent
    learns from both sides of every experience, so neither its critic nor its actor can keep
    a bias towards one side of the dock (without it the deterministic SAC and TD3 policies end
    at a systematic signed lateral offset of 3 to 5 and dock from one side only)."""
    import torch
    from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer

    base = NStepReplayBuffer if n_steps > 1 else ReplayBuffer

    class MirroredReplayBuffer(base):
        def _get_samples(self, batch_inds, env=None):
            s = super()._get_samples(batch_inds, env)
            flip = torch.rand(s.actions.shape[0], 1, device=s.actions.device) < 0.5
            return s._replace(
                observations=torch.where(flip, mirror_obs(s.observations), s.observations),
                next_observations=torch.where(
                    flip, mirror_obs(s.next_observations), s.next_observations
                ),
                actions=torch.where(flip, -s.actions, s.actions),
            )

    return MirroredReplayBuffer


#: Hyperparameters that take an RL Zoo schedule string: ``"lin_3e-4"`` decays linearly from
#: 3e-4 at the start of training to 0 at its end (SB3's ``LinearSchedule``, saved with the
#: model, so ``PPO.load`` needs nothing else).
SCHEDULED = ("learning_rate", "clip_range", "clip_range_vf")


def schedule(name: str, value: Any) -> Any:
    """``value``, or the linear schedule a ``"lin_<float>"`` string names; another string is
    a ``ValueError`` naming the hyperparameter."""
    if not isinstance(value, str):
        return value
    head, _, num = value.partition("_")
    try:
        start = float(num)
    except ValueError:
        start = math.nan
    if head != "lin" or not math.isfinite(start) or start <= 0:
        raise ValueError(
            f"hyperparams.{name} = {value!r}: allowed a number or 'lin_<positive number>' "
            "(a linear decay to 0 over training)"
        )
    from stable_baselines3.common.utils import LinearSchedule

    return LinearSchedule(start, 0.0, 1.0)


def algo_kwargs(hyperparams: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """The algorithm's constructor arguments from ``[hyperparams]`` and the reward scale."""
    hp = dict(hyperparams)
    scale = float(hp.pop("reward_scale", 1.0))
    noise_type = hp.pop("noise_type", None)
    noise_std = hp.pop("noise_std", None)
    theta = float(hp.pop("noise_theta", 0.1))
    if hp.pop("mirror", False):  # the n-step returns then come from the buffer's own kwargs
        n = int(hp.pop("n_steps", 1))
        hp["replay_buffer_class"] = mirrored_buffer(n)
        if n > 1:
            hp["replay_buffer_kwargs"] = {"n_steps": n, "gamma": float(hp.get("gamma", 0.99))}
    if noise_type is not None or noise_std is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        kind = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
        if (noise_type or "normal") not in kind:
            raise ValueError(f"noise_type must be one of {', '.join(kind)}, got {noise_type!r}")
        std = float(0.1 if noise_std is None else noise_std)
        if noise_type == "ornstein-uhlenbeck":  # x' = x - theta x + sigma eps (dt = 1)
            sigma = std * np.sqrt(2 * theta - theta**2)
            hp["action_noise"] = OrnsteinUhlenbeckActionNoise(
                np.zeros(1), sigma * np.ones(1), theta=theta, dt=1.0
            )
        else:
            hp["action_noise"] = NormalActionNoise(np.zeros(1), std * np.ones(1))
    for name in SCHEDULED:
        if name in hp:
            hp[name] = schedule(name, hp[name])
    return hp, scale
