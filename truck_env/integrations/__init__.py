"""Adapters to other RL libraries' interfaces over the core: Stable-Baselines3's ``VecEnv``
(``sb3_vecenv``) and RLlib's env registration (``rllib_env``). Each imports its library, so
import the module you need; ``import truck_env`` imports neither. Layer: below ``benchmark``,
above the core (``docs/architecture.md``)."""
