"""RLlib and Ray for truck-env (the ``ray`` extra): ``ensure_ray`` connects to Ray, and
``register()`` registers ``truck_env/TruckTrailer-v0`` with Tune's registry
(``ray.tune.registry.register_env``), so RLlib's current API stack (RLModule, Learner,
EnvRunner and ConnectorV2) can build it by name on every EnvRunner::

    from ray.rllib.algorithms.ppo import PPOConfig
    from truck_env.integrations.rllib_env import register

    register()
    config = (
        PPOConfig()
        .environment("truck_env/TruckTrailer-v0",
                     env_config={"action_mode": "setpoint", "dynamics": "paper"})
        .env_runners(num_env_runners=1, num_envs_per_env_runner=16,
                     gym_env_vectorize_mode="vector_entry_point")
    )
    algo = config.build_algo()
    algo.train()

``env_config`` holds ``TruckTrailerEnv`` arguments (``action_mode``: ``steer``,
``setpoint``, ``hitch``, ``residual``; ``dynamics``, ``tolerance``, ...). The creator returns
a ``TruckTrailerEnv``; when RLlib asks for a vector env (``gym_env_vectorize_mode=
"vector_entry_point"``, RLlib adds ``num_envs`` to the env config) it returns a
``TruckTrailerVectorEnv`` of ``num_envs_per_env_runner`` rigs stepped in one call into Rust
(with the default ``"sync"`` mode RLlib wraps single envs in Gymnasium's ``SyncVectorEnv``
instead; both give the same episodes).

Ray is started locally with the machine's CPUs unless it is already running in the process
or ``address`` (``"auto"`` or ``"ray://host:10001"``) names a cluster to join.
Training lives in ``truck_env.training.rllib_train``, distributed evaluation in
``truck_env.benchmark.distributed``.
"""

from __future__ import annotations

from typing import Any

import ray

from truck_env.config import ENV_ID
from truck_env.env import TruckTrailerEnv
from truck_env.vector import TruckTrailerVectorEnv

__all__ = ["ENV_ID", "ensure_ray", "register"]


def ensure_ray(address: str | None = None, **init_kwargs: Any) -> None:
    """Connects to Ray: the running instance, the cluster at ``address``, or a new local one
    with the machine's CPUs."""
    if ray.is_initialized():
        return
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    kw.update(init_kwargs)
    if address:
        kw.pop("include_dashboard", None)
        ray.init(address=address, **kw)
    else:
        ray.init(**kw)


def _creator(env_config: dict[str, Any]):

    kw = dict(env_config)
    n = kw.pop("num_envs", None)
    if n is None:
        return TruckTrailerEnv(**kw)
    return TruckTrailerVectorEnv(int(n), **kw)


def register(env_id: str = ENV_ID) -> str:
    """Registers the env with RLlib/Tune under ``env_id`` (``truck_env/TruckTrailer-v0``);
    returns the id. Call it in the driver before building an algorithm."""
    from ray.tune.registry import register_env

    register_env(env_id, _creator)
    return env_id
