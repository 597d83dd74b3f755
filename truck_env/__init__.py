"""truck-env: the truck-and-trailer backer-upper problem as a Gymnasium environment.

``import truck_env`` registers ``truck_env/TruckTrailer-v0`` (and its variants with a mode and
dynamics as defaults, ``truck_env.config.ENV_VARIANTS``); see ``TruckTrailerEnv`` for its
specification and ``docs/architecture.md`` for the layers of the package.
"""

from gymnasium.envs.registration import register, registry

from truck_env._core import __version__ as _core_version
from truck_env.config import DEFAULT_MAX_EPISODE_STEPS, ENV_ID, ENV_VARIANTS, Params, TaskSpec
from truck_env.env import TruckTrailerEnv
from truck_env.onnx import OnnxPolicy
from truck_env.vector import TruckTrailerVectorEnv

__version__ = _core_version

for _id, _kwargs in {ENV_ID: {}, **ENV_VARIANTS}.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="truck_env.env:TruckTrailerEnv",
            vector_entry_point="truck_env.vector:TruckTrailerVectorEnv",
            max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
            kwargs=dict(_kwargs),
        )
del _id, _kwargs

# TruckTrailerVecEnv (the SB3 adapter) is not in __all__: ``from truck_env import *`` must not
# import stable-baselines3 and torch.
__all__ = [
    "ENV_ID",
    "OnnxPolicy",
    "Params",
    "TaskSpec",
    "TruckTrailerEnv",
    "TruckTrailerVectorEnv",
    "__version__",
]


def __getattr__(name: str):
    # The SB3 adapter imports stable-baselines3 (and torch) only when asked for.
    if name == "TruckTrailerVecEnv":
        from truck_env.integrations.sb3_vecenv import TruckTrailerVecEnv

        return TruckTrailerVecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
