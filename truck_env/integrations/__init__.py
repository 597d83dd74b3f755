"""Adapters to other RL libraries' interfaces over the core: Stable-Baselines3's ``VecEnv``
(``sb3``) and RLlib's env registration (``rllib``). Each imports its library, so import the
module you need; ``import truck_env`` imports neither. Layer: below ``evaluation``, above the
core (``docs/architecture.md``)."""
