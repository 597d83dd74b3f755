"""truck-env: the truck-and-trailer backer-upper problem as a Gymnasium environment.

``import truck_env`` registers ``truck_env/TruckTrailer-v0``; see ``TruckTrailerEnv`` for its
specification and ``docs/architecture.md`` for the layers of the package.
"""

from gymnasium.envs.registration import register, registry

from truck_env._core import __version__ as _core_version
from truck_env.config import DEFAULT_MAX_EPISODE_STEPS, ENV_ID, Params
from truck_env.env import TruckTrailerEnv
from truck_env.onnx import OnnxPolicy
from truck_env.vector import TruckTrailerVectorEnv

__version__ = _core_version

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="truck_env.env:TruckTrailerEnv",
        vector_entry_point="truck_env.vector:TruckTrailerVectorEnv",
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )

# TruckTrailerVecEnv (the SB3 adapter) is not in __all__: ``from truck_env import *`` must not
# import stable-baselines3 and torch.
__all__ = [
    "ENV_ID",
    "OnnxPolicy",
    "Params",
    "TruckTrailerEnv",
    "TruckTrailerVectorEnv",
    "__version__",
]


def __getattr__(name: str):
    # The SB3 adapter imports stable-baselines3 (and torch) only when asked for.
    if name == "TruckTrailerVecEnv":
        from truck_env.integrations.sb3 import TruckTrailerVecEnv

        return TruckTrailerVecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
