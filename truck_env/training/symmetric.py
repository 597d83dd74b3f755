"""Mirror-equivariant ("odd") actors for SB3's TD3 and SAC: the policy's action is odd in the
mirror ``(x, y, alpha, beta) -> (-x, y, -alpha, -beta)`` by construction.

The env is exactly mirror-symmetric (negating x, alpha, beta and the action maps trajectories
onto trajectories with the same rewards), so an optimal policy is odd. An ordinary MLP actor is
not: trained from scratch, its deterministic policy settles on a signed lateral offset at the
dock line and docks from one side only (see baselines/README.md). Mirrored replay samples
(``mirror = true``) shrink that bias without removing it. With ``odd_actor = true`` in a
config's ``[hyperparams]`` the actor is

    pi(s) = (f(s) - f(M s)) / 2        (TD3: f is SB3's actor network, tanh included)
    mean(s) = (m(s) - m(M s)) / 2,     log_std(s) = (l(s) + l(M s)) / 2      (SAC)

so ``pi(M s) = -pi(s)`` exactly, and on the centre line ``x = alpha = beta = 0`` the action is
0. The critic is SB3's own. The classes are importable by name, so a saved model loads with
``TD3.load`` / ``SAC.load`` alone (SB3 pickles the policy class by reference; truck_env must be
installed, as it is to use the model). ``truck-env export`` writes them to ONNX (two passes
of the network); ``export-safe`` refuses them (it rebuilds SB3's stock policies only).
"""

from __future__ import annotations

from typing import Any

import torch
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


#: The odd policy class of each algorithm that has one.
ODD_POLICIES = {"TD3": OddTD3Policy, "SAC": OddSACPolicy}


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
