"""truck-env: the truck-and-trailer backer-upper problem as a Gymnasium environment.

``import truck_env`` registers ``truck_env/TruckTrailer-v0``; see ``TruckTrailerEnv`` for its
specification.
"""

from gymnasium.envs.registration import register, registry

from truck_env._core import __version__ as _core_version
from truck_env.env import DEFAULT_MAX_EPISODE_STEPS, Params, TruckTrailerEnv
from truck_env.vector import TruckTrailerVectorEnv

__version__ = _core_version
ENV_ID = "truck_env/TruckTrailer-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="truck_env.env:TruckTrailerEnv",
        vector_entry_point="truck_env.vector:TruckTrailerVectorEnv",
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )

__all__ = [
    "ENV_ID",
    "Params",
    "TruckTrailerEnv",
    "TruckTrailerVecEnv",
    "TruckTrailerVectorEnv",
    "__version__",
]


def __getattr__(name: str):
    # The SB3 adapter imports stable-baselines3 (and torch) only when asked for.
    if name == "TruckTrailerVecEnv":
        from truck_env import vector

        return vector.TruckTrailerVecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
