"""Mirror-equivariant ("odd") actors for SB3's TD3, SAC, PPO and A2C: the policy's action is
odd in the mirror ``(x, y, alpha, beta) -> (-x, y, -alpha, -beta)`` by construction.

The env is exactly mirror-symmetric (negating x, alpha, beta and the action maps trajectories
onto trajectories with the same rewards), so an optimal policy is odd. An ordinary MLP actor is
not: trained from scratch, its deterministic policy settles on a signed lateral offset at the
dock line and docks from one side only (see baselines/README.md). Mirrored replay samples
(``mirror = true``) shrink that bias without removing it. With ``odd_actor = true`` in a
config's ``[hyperparams]`` the actor is

    pi(s) = (f(s) - f(M s)) / 2        (TD3: f is SB3's actor network, tanh included)
    mean(s) = (m(s) - m(M s)) / 2,     log_std(s) = (l(s) + l(M s)) / 2      (SAC)
    mean(s) = (m(s) - m(M s)) / 2,     log_std: SB3's state-independent one  (PPO, A2C)

so ``pi(M s) = -pi(s)`` exactly, and on the centre line ``x = alpha = beta = 0`` the action is
0. The critic (PPO's and A2C's value net too) is SB3's own. The classes are importable by
name, so a saved model loads with ``TD3.load`` / ``SAC.load`` / ``PPO.load`` alone (SB3 pickles
the policy class by reference; truck_env must be installed, as it is to use the model).
``truck-env export`` writes them to ONNX (two passes of the network); ``export-safe`` refuses
them (it rebuilds SB3's stock policies only).
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.sac.policies import Actor as SACActor
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import Actor as TD3Actor
from stable_baselines3.td3.policies import TD3Policy

from truck_env.training.hyperparams import mirror_obs


class OddTD3Actor(TD3Actor):
    """TD3's actor, made odd in the mirror: ``(f(s) - f(M s)) / 2``."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        a = self.mu(self.extract_features(obs, self.features_extractor))
        b = self.mu(self.extract_features(mirror_obs(obs), self.features_extractor))
        return 0.5 * (a - b)


class OddTD3Policy(TD3Policy):
    """SB3's ``TD3Policy`` with ``OddTD3Actor`` (its actor and target actor)."""

    def make_actor(self, features_extractor=None) -> OddTD3Actor:
        kw = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return OddTD3Actor(**kw).to(self.device)


class OddSACActor(SACActor):
    """SAC's actor with an odd mean and an even log-std: the squashed Gaussian of the
    mirrored state is the mirror image of the state's."""

    def get_action_dist_params(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor,
                                                                   dict[str, Any]]:  # fmt: skip
        if self.use_sde:
            raise ValueError("odd_actor: use_sde is not supported")
        mean, log_std, kw = super().get_action_dist_params(obs)
        mean_m, log_std_m, _ = super().get_action_dist_params(mirror_obs(obs))
        return 0.5 * (mean - mean_m), 0.5 * (log_std + log_std_m), kw


class OddSACPolicy(SACPolicy):
    """SB3's ``SACPolicy`` with ``OddSACActor``."""

    def make_actor(self, features_extractor=None) -> OddSACActor:
        kw = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return OddSACActor(**kw).to(self.device)


class OddActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` (PPO, A2C) with the Gaussian's mean odd in the mirror,
    ``(m(s) - m(M s)) / 2`` where ``m`` is the actor's MLP and ``action_net``; the log-std is
    SB3's state-independent parameter (even), the value net SB3's own. A ``Box`` action space
    only (a diagonal Gaussian); ``use_sde`` is refused."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        if not isinstance(self.action_dist, DiagGaussianDistribution):
            raise ValueError(
                "odd_actor: needs a Box action space and use_sde = false (a diagonal Gaussian), "
                f"got {type(self.action_dist).__name__}"
            )

    def _one_mean(self, obs: torch.Tensor) -> torch.Tensor:
        features = BasePolicy.extract_features(self, obs, self.pi_features_extractor)
        return self.action_net(self.mlp_extractor.forward_actor(features))

    def odd_mean(self, obs: torch.Tensor) -> torch.Tensor:
        """The distribution's mean (the deterministic action before ``predict``'s clip)."""
        obs = obs.float()
        return 0.5 * (self._one_mean(obs) - self._one_mean(mirror_obs(obs)))

    def get_distribution(self, obs: torch.Tensor) -> DiagGaussianDistribution:
        return self.action_dist.proba_distribution(self.odd_mean(obs), self.log_std)

    def forward(self, obs: torch.Tensor, deterministic: bool = False):
        distribution = self.get_distribution(obs)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        return actions, self.predict_values(obs), log_prob

    def evaluate_actions(self, obs: torch.Tensor, actions: torch.Tensor):
        distribution = self.get_distribution(obs)
        log_prob = distribution.log_prob(actions)
        return self.predict_values(obs), log_prob, distribution.entropy()


#: The odd policy class of each algorithm that has one.
ODD_POLICIES = {
    "TD3": OddTD3Policy, "SAC": OddSACPolicy, "PPO": OddActorCriticPolicy,
    "A2C": OddActorCriticPolicy,
}  # fmt: skip


def odd_policy(algo: str, hp: dict[str, Any]) -> type | None:
    """The policy class ``hyperparams.odd_actor`` asks for (popped from ``hp``), or None when
    it is off: a ``ValueError`` if it is not a bool, for an algorithm without an odd policy,
    or beside ``use_sde``. The trainer and the RL Zoo files both read it here."""
    odd = hp.pop("odd_actor", False)
    if not isinstance(odd, bool):
        raise ValueError(f"hyperparams.odd_actor must be true or false, got {odd!r}")
    if not odd:
        return None
    if algo not in ODD_POLICIES:
        raise ValueError(
            f"hyperparams.odd_actor: allowed for {', '.join(ODD_POLICIES)}, not {algo}"
        )
    if hp.get("use_sde"):
        raise ValueError("hyperparams.odd_actor: not allowed with use_sde = true")
    return ODD_POLICIES[algo]
