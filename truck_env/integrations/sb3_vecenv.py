"""Stable-Baselines3's ``VecEnv`` over the Rust core's ``Batch`` (the ``sb3`` extra).

Importing this module imports stable-baselines3 (and torch); ``truck_env.TruckTrailerVecEnv``
imports it on first use, so ``import truck_env`` never does. See ``docs/architecture.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as e:  # pragma: no cover - exercised only without SB3
    raise ImportError(
        "TruckTrailerVecEnv needs stable-baselines3: pip install 'truck-env[sb3]'"
    ) from e

from truck_env import _core
from truck_env.config import (
    OBS_BOUND,
    OUTCOMES,
    Params,
    TaskSpec,
    as_flag,
    choice,
    info_params,
    parse_start,
    parse_state,
    reset_options,
)
from truck_env.vector import DOCKED, Core, core_seeds

__all__ = ["TruckTrailerVecEnv"]


class _SubEnv:
    """Sub-env ``i`` of ``TruckTrailerVecEnv`` as ``get_attr``/``set_attr``/``env_method`` see
    it. Its own: ``state()``, ``steps``, ``outcome``, ``render()`` and any attribute a user sets
    on it (``set_attr``/``set_wrapper_attr``, kept per sub-env). Shared, read-only: the
    configuration every sub-env has (``SHARED``). Anything else, the methods that act on the
    whole batch (``reset``, ``step``, ``close``, ...) included, raises ``AttributeError``."""

    SHARED = (
        "action_mode", "task", "config", "params", "max_episode_steps", "render_mode", "metadata",
        "observation_space", "action_space",
    )  # fmt: skip
    OWN = ("state", "steps", "outcome", "render", "get_wrapper_attr", "set_wrapper_attr")

    def __init__(self, vec: Any, i: int):
        self._vec = vec
        self._i = i

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        user = self._vec._user_attrs[self._i]
        if name in user:
            return user[name]
        if name in self.SHARED:
            return getattr(self._vec, name)
        raise AttributeError(
            f"sub-env {self._i} of TruckTrailerVecEnv has no attribute {name!r}: it has "
            f"{', '.join(self.OWN)}, the shared {', '.join(self.SHARED)}, and what set_attr put "
            "there; reset, step and close act on the whole VecEnv, call them on it"
        )

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def set_wrapper_attr(self, name: str, value: Any, *, force: bool = True) -> bool:
        if name.startswith("_") or name in self.SHARED or name in self.OWN:
            raise AttributeError(
                f"cannot set {name!r} on sub-env {self._i} of TruckTrailerVecEnv: "
                + (
                    "the sub-envs share one configuration, fixed at construction (build a new "
                    "TruckTrailerVecEnv to change it)"
                    if name in self.SHARED
                    else "it is the sub-env's own state"
                )
            )
        self._vec._user_attrs[self._i][name] = value
        return True

    def state(self) -> tuple[float, float, float, float]:
        return tuple(float(v) for v in self._vec._c.batch.states()[self._i])

    @property
    def steps(self) -> int:
        return int(self._vec._c.batch.steps()[self._i])

    @property
    def outcome(self) -> str:
        return OUTCOMES[int(self._vec._c.batch.outcomes()[self._i])]

    def render(self):
        return self._vec._c.frame(self._i)


class TruckTrailerVecEnv(VecEnv):
    """A Stable-Baselines3 ``VecEnv`` of N ``TruckTrailerEnv`` rigs stepped in Rust.

    Equivalent, step for step, to ``DummyVecEnv([lambda: TruckTrailerEnv(**kwargs)] * N)``:
    same observations, rewards (float32), dones and infos. ``seed(s)`` then ``reset()``
    seeds sub-env ``i`` as ``TruckTrailerEnv().reset(seed=s + i)`` (SB3's convention).
    Episodes reset within the step that ends them: ``infos[i]["terminal_observation"]``
    holds the terminal observation, ``infos[i]["TimeLimit.truncated"]`` is set on every
    step, ``infos[i]["is_success"]`` at episode ends, and ``reset_infos[i]`` is the new
    episode's info. Every info (and ``reset_infos``) has the keys and numpy scalar types of
    ``TruckTrailerEnv``'s (see its ## Info: ``is_success`` False until the step that docks,
    ``outcome_code``). The constructor takes ``num_envs`` and ``TruckTrailerEnv``'s
    arguments (the task, a ``TaskSpec`` or its keyword arguments, ``render_mode`` and
    ``outcome_name``), so ``functools.partial(TruckTrailerVecEnv, ...)`` pickles; ``vec.task``
    is the task.

    The options ``start``, ``randomize``, ``obs_noise`` and ``steer_rate`` are
    ``TruckTrailerEnv``'s (see its docstring), per sub-env as there; with ``randomize`` every
    info (and ``reset_infos``) carries the sub-env's ``v``, ``cab_length`` and
    ``trailer_length`` (a terminal info: the ended episode's). ``set_options({"start": box})``
    before ``reset()`` draws the new episodes from ``box``: as for ``"state"``, give it to every
    sub-env or none (the same box for all; it applies to that reset only).

    ``get_attr``/``set_attr``/``env_method`` honour ``indices``: each sub-env has its own
    ``state()``, ``steps``, ``outcome``, ``render()``, ``get_wrapper_attr``,
    ``set_wrapper_attr`` and the attributes ``set_attr`` gives it (kept per sub-env); the
    shared configuration (``action_mode``, ``task``, ``config``, ``params``, ``max_episode_steps``,
    ``render_mode``, ``metadata``, the spaces) can be read but not set (it is fixed at
    construction). ``env_method("reset")``, ``"step"`` or ``"close"`` raise
    ``AttributeError``: the sub-envs step and reset together, through the VecEnv.
    """

    def __init__(
        self,
        num_envs: int = 1,
        task: TaskSpec | None = None,
        render_mode: str | None = None,
        *,
        outcome_name: bool = True,
        **kwargs: Any,
    ):
        if render_mode is not None:
            choice("render_mode", render_mode, ("rgb_array",))
        self._outcome_name = as_flag("outcome_name", outcome_name)
        self._c = Core(num_envs, AutoresetMode.SAME_STEP, TaskSpec.of(task, **kwargs))
        #: The task every sub-env runs (``truck_env.config.TaskSpec``).
        self.task = self._c.task
        self.action_mode = self.task.action_mode
        self.config = self._c.config
        self.render_mode = render_mode
        self._actions: np.ndarray | None = None
        self._np_random: np.random.Generator | None = None
        self._user_attrs: list[dict[str, Any]] = [{} for _ in range(self._c.n)]
        if render_mode is not None:
            self._c.track_paths()
        super().__init__(
            self._c.n,
            spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(4,), dtype=np.float32),
            spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32),
        )

    @property
    def params(self) -> Params:
        return self.task.rig

    @property
    def max_episode_steps(self) -> int:
        return self.config.max_episode_steps

    def _seed_for_reset(self) -> None:
        c = self._c
        given = [(i, s) for i, s in enumerate(self._seeds) if s is not None]
        if len(given) == c.n:
            c.seed_all([int(s) for _, s in given])
            return
        if given:
            c.batch.seed_at([i for i, _ in given], core_seeds([s for _, s in given]))
        if not c.seeded:
            # As each unseeded TruckTrailerEnv would: a fresh random seed per sub-env.
            rng = np.random.default_rng()
            missing = [i for i, s in enumerate(self._seeds) if s is None]
            c.batch.seed_at(missing, [int(v) for v in rng.integers(0, 2**63, len(missing))])
        c.seeded = True

    def reset(self):
        c = self._c
        self._seed_for_reset()
        opts = [reset_options(o) for o in self._options]
        with_state = [o for o in opts if "state" in o]
        with_start = [o for o in opts if "start" in o]
        states = start = None
        if with_state:
            if len(with_state) != c.n:
                raise ValueError("reset option 'state' must be given for every sub-env or for none")
            states = np.ascontiguousarray([parse_state(o["state"]) for o in opts], dtype=np.float64)
        if with_start:
            boxes = [parse_start(o["start"], name="options.start") for o in with_start]
            if len(with_start) != c.n or any(b != boxes[0] for b in boxes):
                raise ValueError(
                    "reset option 'start' must be given for every sub-env or for none, the same "
                    "box for all"
                )
            start = boxes[0]
        obs, state, steps = c.reset(states, start)
        # One dict per sub-env, made in Rust (a Python comprehension was half of a step).
        self.reset_infos = _core.step_infos(state, steps, False, self._outcome_name)
        if c.randomized:
            for info, p in zip(self.reset_infos, c.params().tolist(), strict=True):
                info.update(info_params(p))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        c = self._c
        if not c.started:
            raise RuntimeError("call reset() before step()")
        actions, self._actions = self._actions, None
        before = c.params().tolist() if c.randomized else None
        obs, rewards, terminated, truncated, codes, state, steps, n_done, fo, fs, fsn = c.step(
            actions
        )
        dones = terminated | truncated
        # As in reset, with TimeLimit.truncated.
        infos = _core.step_infos(state, steps, True, self._outcome_name)
        if before is not None:
            for info, p in zip(infos, c.params().tolist(), strict=True):
                info.update(info_params(p))
        for i in np.flatnonzero(dones).tolist() if n_done else ():
            reset_info = infos[i]
            del reset_info["TimeLimit.truncated"]
            self.reset_infos[i] = reset_info
            x, y, a, b = fs[i]  # numpy scalars, as TruckTrailerEnv's info holds them
            code = codes[i]
            infos[i] = {
                "x": x, "y": y, "alpha": a, "beta": b,
                "steps": fsn[i], "outcome": OUTCOMES[code], "outcome_code": code,
                "is_success": np.array(code == DOCKED),
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                "terminal_observation": fo[i].copy(),
            }  # fmt: skip
            if not self._outcome_name:
                del infos[i]["outcome"]
            if before is not None:
                infos[i].update(info_params(before[i]))
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int | np.integer):
            indices = [indices]
        out = [int(i) for i in indices]
        for i in out:
            if not -self.num_envs <= i < self.num_envs:
                raise IndexError(
                    f"sub-env index {i} out of range: allowed 0 to {self.num_envs - 1}"
                )
        return [i % self.num_envs for i in out]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(_SubEnv(self, i), attr_name) for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for i in self._indices(indices):
            _SubEnv(self, i).set_wrapper_attr(attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: Any = None, **method_kwargs
    ) -> list[Any]:
        return [
            getattr(_SubEnv(self, i), method_name)(*method_args, **method_kwargs)
            for i in self._indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return [self._c.frame(i) for i in range(self.num_envs)]

    def __getstate__(self):
        return {
            "kwargs": {
                "num_envs": self.num_envs,
                "task": self.task,
                "render_mode": self.render_mode,
                "outcome_name": self._outcome_name,
            },
            "seeded": self._c.seeded,
            "started": self._c.started,
            "snapshot": self._c.batch.snapshot(),
            "seeds": list(self._seeds),
            "options": list(self._options),
            "reset_infos": list(self.reset_infos),
            "user_attrs": self._user_attrs,
            "paths": self._c.paths,
        }

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        self._c.seeded = state["seeded"]
        self._c.started = state["started"]
        self._c.batch.restore(state["snapshot"])
        self._seeds = state["seeds"]
        self._options = state["options"]
        self.reset_infos = state["reset_infos"]
        self._user_attrs = state["user_attrs"]
        self._c.paths = state["paths"]
