"""Natively batched vector environments over the Rust core's ``Batch``.

- ``TruckTrailerVectorEnv``: a ``gymnasium.vector.VectorEnv`` (``gymnasium.make_vec``'s
  ``vector_entry_point`` for ``truck_env/TruckTrailer-v0``).
- ``TruckTrailerVecEnv``: a Stable-Baselines3 ``VecEnv`` over the same core (SB3 is imported
  only when it is built).

Both step all N rigs in one call into Rust, which writes into numpy arrays, releases the GIL
and, for large N, splits the work across threads.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from truck_env import _core
from truck_env.env import (
    OBS_BOUND,
    Params,
    _choice,
    config_from,
    parse_state,
    task_kwargs,
)

__all__ = ["TruckTrailerVectorEnv", "core_seed", "make_vector_env"]

OUTCOMES = ("running", "docked", "missed", "jackknifed", "out_of_bounds", "truncated")
_OUTCOME_OBJ = np.array(OUTCOMES, dtype=object)
_DOCKED = 1


def core_seed(seed: int) -> int:
    """The core RNG seed that ``TruckTrailerEnv().reset(seed=seed)`` gives its episode."""
    return int(seeding.np_random(int(seed))[0].integers(0, 2**63))


def _autoreset_mode(mode: Any) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        value = mode
    else:
        try:
            value = AutoresetMode(mode)
        except ValueError:
            names = {
                "next_step": AutoresetMode.NEXT_STEP,
                "same_step": AutoresetMode.SAME_STEP,
                "disabled": AutoresetMode.DISABLED,
            }
            if mode not in names:
                raise ValueError(
                    f"unknown autoreset_mode {mode!r}: allowed AutoresetMode.NEXT_STEP or "
                    "AutoresetMode.SAME_STEP"
                ) from None
            value = names[mode]
    if value == AutoresetMode.DISABLED:
        raise ValueError(
            "autoreset_mode DISABLED is not supported by the native vector env: allowed "
            "AutoresetMode.NEXT_STEP or AutoresetMode.SAME_STEP (for DISABLED, use "
            'gymnasium.make_vec(..., vectorization_mode="sync"))'
        )
    return value


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class _Core:
    """Shared plumbing of both adapters: the core batch, its buffers and seeding."""

    def __init__(
        self,
        num_envs: int,
        autoreset: AutoresetMode,
        action_mode: str,
        dynamics: str,
        params: Params | Mapping[str, float] | None,
        tolerance: str,
        tol_x: float | None,
        tol_alpha: float | None,
        max_episode_steps: int,
        y_max: float,
        flc_c: Any = None,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise TypeError(f"num_envs must be an integer, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"invalid num_envs = {num_envs}: allowed an integer >= 1")
        self.n = n = int(num_envs)
        self.kwargs = task_kwargs(
            action_mode=action_mode,
            dynamics=dynamics,
            params=params,
            tolerance=tolerance,
            tol_x=tol_x,
            tol_alpha=tol_alpha,
            max_episode_steps=max_episode_steps,
            y_max=y_max,
            flc_c=flc_c,
        )
        self.config = config_from(self.kwargs)
        mode = "same_step" if autoreset == AutoresetMode.SAME_STEP else "next_step"
        self.same_step = autoreset == AutoresetMode.SAME_STEP
        self.batch = _core.Batch(self.config, n, action_mode, mode, self.kwargs["flc_c"])
        self.seeded = False
        self.started = False
        self.all_true = _readonly(np.ones(n, dtype=np.bool_))
        self.running = _readonly(np.full(n, "running", dtype=object))
        self.paths: _Paths | None = None

    def track_paths(self) -> None:
        """Keep every sub-env's path in its current episode, for rendering."""
        self.paths = _Paths(self.n, self.same_step)

    def seed_all(self, seeds: Sequence[int]) -> None:
        self.batch.seed([core_seed(s) for s in seeds])
        self.seeded = True

    def reset(self, states: np.ndarray | None):
        n = self.n
        obs = np.empty((n, 4), dtype=np.float32)
        state = np.empty((n, 4), dtype=np.float64)
        steps = np.empty(n, dtype=np.int64)
        self.batch.reset(obs, state, steps, states=states)
        self.started = True
        if self.paths is not None:
            self.paths.reset(state)
        return obs, state, steps

    def step(self, actions: Any):
        """``(obs, rewards, terminated, truncated, codes, state, steps, n_done, final_obs,
        final_state, final_steps)``, all fresh arrays (``final_*`` None in NEXT_STEP)."""
        out = self._step(actions)
        if self.paths is not None:
            self.paths.step(out[5], out[2] | out[3])
        return out

    def _step(self, actions: Any):
        if isinstance(actions, np.ndarray) and actions.ndim > 0:
            try:
                return self.batch.step_alloc(actions)
            except TypeError:
                pass  # not a contiguous float32/float64 array: convert, then step
        if np.ndim(actions) == 0:
            raise TypeError(
                f"actions must have shape ({self.n}, 1) or ({self.n},), one per sub-env, got "
                f"the scalar {actions!r}"
            )
        try:
            a = np.ascontiguousarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise TypeError(f"actions must be a float array, got {actions!r}") from e
        return self.batch.step_alloc(a)

    def frame(self, i: int) -> np.ndarray:
        """Sub-env ``i`` drawn as ``TruckTrailerEnv.render`` draws it (with its path in the
        current episode when paths are tracked)."""
        from truck_env.render import render_rgb

        s = self.batch.states()[i]
        path = self.paths.of(i) if self.paths is not None else np.zeros((0, 2))
        return render_rgb(
            tuple(float(v) for v in s),
            Params(**self.kwargs["params"]),
            path,
            y_max=self.config.y_max,
            x_limit=self.config.x_limit,
            tol_x=self.config.tol_x,
        )

    def outcome_names(self, codes: np.ndarray, n_done: int) -> np.ndarray:
        """The outcome names of a NEXT_STEP step as a fresh object array."""
        out = self.running.copy()
        if n_done:
            idx = np.flatnonzero(codes)
            out[idx] = _OUTCOME_OBJ[codes[idx]]
        return out


class _Paths:
    """Every sub-env's rear positions ``(x, y)`` in its current episode: one ``(N, 2)`` row
    per step, and the row at which each sub-env's episode began (rows that no sub-env needs
    any more are dropped)."""

    def __init__(self, n: int, same_step: bool):
        self.same_step = same_step
        self.rows: list[np.ndarray] = []
        self.start = np.zeros(n, dtype=np.int64)
        self.pending = np.zeros(n, dtype=np.bool_)

    def reset(self, state: np.ndarray) -> None:
        self.rows = [state[:, :2].copy()]
        self.start[:] = 0
        self.pending[:] = False

    def step(self, state: np.ndarray, done: np.ndarray) -> None:
        self.rows.append(state[:, :2].copy())
        here = len(self.rows) - 1
        # SAME_STEP: an env that ended is already in its next episode; NEXT_STEP: an env that
        # ended in the previous step was reset by this one.
        self.start[done if self.same_step else self.pending] = here
        if not self.same_step:
            self.pending = done.copy()
        first = int(self.start.min())
        if first:
            del self.rows[:first]
            self.start -= first

    def of(self, i: int) -> np.ndarray:
        return np.array([r[i] for r in self.rows[self.start[i] :]], dtype=np.float64)


class TruckTrailerVectorEnv(VectorEnv):
    """N rigs of ``truck_env/TruckTrailer-v0`` stepped in one call into Rust.

    Each sub-env is exactly ``TruckTrailerEnv`` (see its docstring for the task, spaces,
    rewards and episode end): same arguments, same observations, rewards, flags and ``info``
    keys, bit for bit.

    ## Creating it

    ```python
    import gymnasium as gym
    import truck_env
    envs = gym.make_vec("truck_env/TruckTrailer-v0", num_envs=256)  # this class
    envs = truck_env.TruckTrailerVectorEnv(256, action_mode="setpoint",
                                           autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    ```

    Arguments: ``num_envs``, ``autoreset_mode`` (``AutoresetMode.NEXT_STEP``, the default, or
    ``AutoresetMode.SAME_STEP``; their string values are accepted too; ``AutoresetMode.DISABLED``
    is refused with a ``ValueError`` at construction: the core resets an ended sub-env by itself,
    and ``reset(options={"reset_mask": ...})`` is not supported; for DISABLED use
    ``gymnasium.make_vec(..., vectorization_mode="sync", vector_kwargs={"autoreset_mode":
    AutoresetMode.DISABLED})``), then every argument of
    ``TruckTrailerEnv`` (``action_mode``, ``dynamics``, ``params``, ``tolerance``, ``tol_x``,
    ``tol_alpha``, ``max_episode_steps``, ``y_max``, ``render_mode``, ``flc_c``).

    ## Spaces

    ``single_observation_space = Box(-2, 2, (4,), float32)``, ``single_action_space =
    Box(-1, 1, (1,), float32)``; batched: observations ``(N, 4)`` float32, actions ``(N, 1)``
    (``(N,)`` is accepted too), float32 or float64. Rewards are float64, flags bool.

    ## Seeding

    ``reset(seed=s)`` seeds sub-env ``i`` exactly as ``TruckTrailerEnv().reset(seed=s + i)``
    does, i.e. its core RNG gets ``gymnasium.utils.seeding.np_random(s + i)[0].integers(0,
    2**63)`` (``truck_env.vector.core_seed(s + i)``); this is also what
    ``gymnasium.vector.SyncVectorEnv`` does with single envs. So sub-env ``i`` of a vector env
    reset with seed ``s`` gives, bit for bit, the trajectory of a single env reset with seed
    ``s + i`` and reset without a seed after every episode. ``reset()`` without a seed seeds
    every sub-env from ``self.np_random`` the first time and then continues each one's RNG.
    ``reset(options={"state": states})`` starts from exact states: shape ``(N, 4)`` or one
    ``(4,)`` state for all, ``(x, y, alpha, beta)`` in degrees.

    ## Autoreset (Gymnasium 1.x; ``metadata["autoreset_mode"]``)

    - ``NEXT_STEP``: a sub-env whose episode ended in step t is reset by step t + 1, whose
      action for it is ignored; that step returns the new episode's first observation, reward
      0, ``terminated = truncated = False`` and the reset's info.
    - ``SAME_STEP``: a sub-env whose episode ends is reset within the same step: the returned
      observation and info are the new episode's; ``infos["final_obs"]`` (an object array,
      ``None`` elsewhere) and ``infos["final_info"]`` (a dict of arrays) hold the terminal
      observation and info, masked by ``infos["_final_obs"]`` and ``infos["_final_info"]``.

    ## Infos

    A dict of arrays, each with its boolean mask ``_key``, as ``SyncVectorEnv`` builds them:
    ``x``, ``y``, ``alpha``, ``beta`` (float64, degrees), ``steps`` (int64) and ``outcome``
    (object array of names) for every sub-env; ``is_success`` (bool) only for sub-envs whose
    episode ended in this step (the key is absent when none did). Masks that are all true are
    shared read-only arrays.

    ## Rendering

    ``render_mode="rgb_array"``: ``render()`` returns a tuple of ``num_envs`` frames, as
    Gymnasium's ``VectorEnv.render`` contract says (so ``gymnasium.wrappers.vector.RecordVideo``
    and ``HumanRendering`` work); frame ``i`` is sub-env ``i`` drawn as
    ``TruckTrailerEnv.render`` draws it, with its path in the current episode.

    ## Step limit

    ``max_episode_steps`` (default 1000) is each sub-env's own limit, reported as outcome
    ``truncated`` with ``is_success`` False, exactly as ``TruckTrailerEnv`` reports it, so
    ``gymnasium.make_vec(ID, num_envs=N, max_episode_steps=M)`` gives the same episodes, outcomes
    and infos in the ``vector_entry_point`` (this class), ``sync`` and ``async`` modes.

    ## Threads

    Batches of at least ``parallel_threshold`` (1024) sub-envs may be stepped on all cores
    (rayon): with ``autotune`` on (the default) they time threaded against serial stepping
    every few thousand steps and keep the faster (on machines whose cores share a physical
    core, threads only add overhead). The results never depend on it. The GIL is released
    while stepping.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 30,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        action_mode: str = "steer",
        dynamics: str = "paper",
        params: Params | Mapping[str, float] | None = None,
        tolerance: str = "standard",
        tol_x: float | None = None,
        tol_alpha: float | None = None,
        max_episode_steps: int | None = None,
        y_max: float = 300.0,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        flc_c: Any = None,
    ):
        autoreset = _autoreset_mode(autoreset_mode)
        if render_mode is not None:
            _choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self._c = _Core(
            num_envs, autoreset, action_mode, dynamics, params, tolerance, tol_x, tol_alpha,
            max_episode_steps, y_max, flc_c,
        )  # fmt: skip
        self._kwargs = dict(self._c.kwargs, render_mode=render_mode, autoreset_mode=autoreset)
        self.metadata = {**type(self).metadata, "autoreset_mode": autoreset}
        self.num_envs = self._c.n
        self.action_mode = action_mode
        self.render_mode = render_mode
        self.autoreset_mode = autoreset
        self.config = self._c.config
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.single_observation_space = spaces.Box(
            -OBS_BOUND, OBS_BOUND, shape=(4,), dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        if render_mode is not None:
            self._c.track_paths()

    @property
    def params(self) -> Params:
        return Params(**self._kwargs["params"])

    @property
    def max_episode_steps(self) -> int:
        return self.config.max_episode_steps

    @property
    def parallel_threshold(self) -> int:
        """Batches at least this large are stepped on several threads."""
        return self._c.batch.parallel_threshold

    @parallel_threshold.setter
    def parallel_threshold(self, n: int) -> None:
        self._c.batch.parallel_threshold = int(n)

    @property
    def autotune(self) -> bool:
        """On (default): large batches time threaded against serial stepping now and then and
        keep the faster; off: they always run threaded."""
        return self._c.batch.autotune

    @autotune.setter
    def autotune(self, on: bool) -> None:
        self._c.batch.autotune = bool(on)

    def _infos(self, state: np.ndarray, steps: np.ndarray, outcome: np.ndarray) -> dict:
        t = state.T
        m = self._c.all_true
        return {
            "x": t[0], "_x": m, "y": t[1], "_y": m,
            "alpha": t[2], "_alpha": m, "beta": t[3], "_beta": m,
            "steps": steps, "_steps": m, "outcome": outcome, "_outcome": m,
        }  # fmt: skip

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        """Starts a new episode in every sub-env. ``seed``: an int ``s`` (sub-env ``i`` gets
        ``s + i``, see the class docstring) or one seed per sub-env."""
        super().reset(seed=seed if isinstance(seed, int | np.integer) or seed is None else None)
        c = self._c
        if seed is not None:
            if isinstance(seed, int | np.integer):
                seeds = [int(seed) + i for i in range(c.n)]
            else:
                seeds = [int(s) for s in seed]
                if len(seeds) != c.n:
                    raise ValueError(f"expected {c.n} seeds, got {len(seeds)}")
            c.seed_all(seeds)
        elif not c.seeded:
            c.batch.seed([int(s) for s in self.np_random.integers(0, 2**63, size=c.n)])
            c.seeded = True
        states = None
        if options is not None:
            if not isinstance(options, Mapping):
                raise TypeError(f"options must be a dict, got {type(options).__name__}")
            unknown = set(options) - {"state"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}: allowed ['state']")
            if "state" in options:
                states = _parse_states(options["state"], c.n)
        obs, state, steps = c.reset(states)
        return obs, self._infos(state, steps, c.running.copy())

    def step(self, actions):
        c = self._c
        if not c.started:
            raise RuntimeError("call reset() before step()")
        obs, rewards, terminated, truncated, codes, state, steps, n_done, fo, fs, fsn = c.step(
            actions
        )
        if c.same_step:
            infos = self._infos(state, steps, c.running)
            if n_done:
                infos.update(self._final(terminated | truncated, codes, fo, fs, fsn))
        else:
            infos = self._infos(state, steps, c.outcome_names(codes, n_done))
            if n_done:
                infos["is_success"] = codes == _DOCKED
                infos["_is_success"] = terminated | truncated
        return obs, rewards, terminated, truncated, infos

    def _final(self, done, codes, final_obs_rows, final_state_rows, final_steps_rows) -> dict:
        n = self._c.n
        idx = np.flatnonzero(done)
        final_obs = np.full(n, None, dtype=object)
        for i in idx:
            final_obs[i] = final_obs_rows[i]
        fs = np.zeros((4, n), dtype=np.float64)
        fs[:, idx] = final_state_rows[idx].T
        steps = np.zeros(n, dtype=np.int64)
        steps[idx] = final_steps_rows[idx]
        outcome = np.full(n, None, dtype=object)
        outcome[idx] = _OUTCOME_OBJ[codes[idx]]
        mask = done
        final_info = {
            "x": fs[0], "_x": mask, "y": fs[1], "_y": mask,
            "alpha": fs[2], "_alpha": mask, "beta": fs[3], "_beta": mask,
            "steps": steps, "_steps": mask, "outcome": outcome, "_outcome": mask,
            "is_success": codes == _DOCKED, "_is_success": mask,
        }  # fmt: skip
        final_info["is_success"] &= done
        return {
            "final_obs": final_obs,
            "_final_obs": done.copy(),
            "final_info": final_info,
            "_final_info": done.copy(),
        }

    def states(self) -> np.ndarray:
        """Every sub-env's state, shape (N, 4): ``(x, y, alpha, beta)``, degrees."""
        return self._c.batch.states()

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per sub-env (``render_mode="rgb_array"``), each as
        ``TruckTrailerEnv.render`` draws it, with the sub-env's path in its current episode."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Set render_mode at initialization, e.g. gym.make_vec("truck_env/TruckTrailer-v0",'
                ' num_envs=N, render_mode="rgb_array")'
            )
            return None
        return tuple(self._c.frame(i) for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        pass

    # Pickling and deepcopy: the constructor's arguments, the RNG and the core's snapshot.
    def __getstate__(self):
        return {
            "kwargs": dict(self._kwargs, num_envs=self.num_envs),
            "np_random": self._np_random,
            "np_random_seed": getattr(self, "_np_random_seed", None),
            "seeded": self._c.seeded,
            "started": self._c.started,
            "snapshot": self._c.batch.snapshot(),
            "spec": self.spec,
            "paths": self._c.paths,
        }

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        self._np_random = state["np_random"]
        self._np_random_seed = state["np_random_seed"]
        self._c.seeded = state["seeded"]
        self._c.started = state["started"]
        self._c.batch.restore(state["snapshot"])
        self.spec = state["spec"]
        self._c.paths = state["paths"]


def _parse_states(states: Any, n: int) -> np.ndarray:
    try:
        a = np.asarray(states, dtype=np.float64)
    except (TypeError, ValueError):
        return np.ascontiguousarray(np.tile(np.asarray(parse_state(states)), (n, 1)))
    if a.shape == (4,):
        parse_state(a.tolist())
        a = np.tile(a, (n, 1))
    if a.shape != (n, 4):
        raise ValueError(f"state must have shape ({n}, 4) or (4,), got shape {a.shape}")
    return np.ascontiguousarray(a)


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> TruckTrailerVectorEnv:
    """``gymnasium.make_vec``'s ``vector_entry_point``: ``TruckTrailerVectorEnv(num_envs,
    **kwargs)``."""
    return TruckTrailerVectorEnv(num_envs=num_envs, **kwargs)


_SB3_CLASS: type | None = None


def __getattr__(name: str):
    # TruckTrailerVecEnv needs stable-baselines3, which imports torch: build it on first use.
    if name == "TruckTrailerVecEnv":
        global _SB3_CLASS
        if _SB3_CLASS is None:
            _SB3_CLASS = _build_sb3_vec_env()
        return _SB3_CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _SubEnv:
    """Sub-env ``i`` of ``TruckTrailerVecEnv`` as ``get_attr``/``set_attr``/``env_method`` see
    it. Its own: ``state()``, ``steps``, ``outcome``, ``render()`` and any attribute a user sets
    on it (``set_attr``/``set_wrapper_attr``, kept per sub-env). Shared, read-only: the
    configuration every sub-env has (``SHARED``). Anything else, the methods that act on the
    whole batch (``reset``, ``step``, ``close``, ...) included, raises ``AttributeError``."""

    SHARED = (
        "action_mode", "config", "params", "max_episode_steps", "render_mode", "metadata",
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


def _build_sb3_vec_env() -> type:
    try:
        from stable_baselines3.common.vec_env import VecEnv
    except ImportError as e:  # pragma: no cover - exercised only without SB3
        raise ImportError(
            "TruckTrailerVecEnv needs stable-baselines3: pip install 'truck-env[sb3]'"
        ) from e

    class TruckTrailerVecEnv(VecEnv):
        """A Stable-Baselines3 ``VecEnv`` of N ``TruckTrailerEnv`` rigs stepped in Rust.

        Equivalent, step for step, to ``DummyVecEnv([lambda: TruckTrailerEnv(**kwargs)] * N)``:
        same observations, rewards (float32), dones and infos. ``seed(s)`` then ``reset()``
        seeds sub-env ``i`` as ``TruckTrailerEnv().reset(seed=s + i)`` (SB3's convention).
        Episodes reset within the step that ends them: ``infos[i]["terminal_observation"]``
        holds the terminal observation, ``infos[i]["TimeLimit.truncated"]`` is set on every
        step, ``infos[i]["is_success"]`` at episode ends, and ``reset_infos[i]`` is the new
        episode's info. The constructor takes plain arguments (``num_envs`` and those of
        ``TruckTrailerEnv``), so ``functools.partial(TruckTrailerVecEnv, ...)`` pickles.

        ``get_attr``/``set_attr``/``env_method`` honour ``indices``: each sub-env has its own
        ``state()``, ``steps``, ``outcome``, ``render()``, ``get_wrapper_attr``,
        ``set_wrapper_attr`` and the attributes ``set_attr`` gives it (kept per sub-env); the
        shared configuration (``action_mode``, ``config``, ``params``, ``max_episode_steps``,
        ``render_mode``, ``metadata``, the spaces) can be read but not set (it is fixed at
        construction). ``env_method("reset")``, ``"step"`` or ``"close"`` raise
        ``AttributeError``: the sub-envs step and reset together, through the VecEnv.
        """

        def __init__(
            self,
            num_envs: int = 1,
            action_mode: str = "steer",
            dynamics: str = "paper",
            params: Params | Mapping[str, float] | None = None,
            tolerance: str = "standard",
            tol_x: float | None = None,
            tol_alpha: float | None = None,
            max_episode_steps: int | None = None,
            y_max: float = 300.0,
            render_mode: str | None = None,
            flc_c: Any = None,
        ):
            if render_mode is not None:
                _choice("render_mode", render_mode, ("rgb_array",))
            self._c = _Core(
                num_envs, AutoresetMode.SAME_STEP, action_mode, dynamics, params, tolerance,
                tol_x, tol_alpha, max_episode_steps, y_max, flc_c,
            )  # fmt: skip
            self._kwargs = dict(self._c.kwargs, render_mode=render_mode)
            self.action_mode = action_mode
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
            return Params(**self._kwargs["params"])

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
                c.batch.seed_at([i for i, _ in given], [core_seed(int(s)) for _, s in given])
            if not c.seeded:
                # As each unseeded TruckTrailerEnv would: a fresh random seed per sub-env.
                rng = np.random.default_rng()
                missing = [i for i, s in enumerate(self._seeds) if s is None]
                c.batch.seed_at(missing, [int(v) for v in rng.integers(0, 2**63, len(missing))])
            c.seeded = True

        def reset(self):
            c = self._c
            self._seed_for_reset()
            with_state = [o for o in self._options if o and "state" in o]
            for o in self._options:
                unknown = set(o or {}) - {"state"}
                if unknown:
                    raise ValueError(f"unknown reset options {sorted(unknown)}: allowed ['state']")
            states = None
            if with_state:
                if len(with_state) != c.n:
                    raise ValueError(
                        "reset option 'state' must be given for every sub-env or for none"
                    )
                states = np.ascontiguousarray(
                    [parse_state(o["state"]) for o in self._options], dtype=np.float64
                )
            obs, state, steps = c.reset(states)
            self.reset_infos = [
                {"x": r[0], "y": r[1], "alpha": r[2], "beta": r[3], "steps": s,
                 "outcome": "running"}
                for r, s in zip(state.tolist(), steps.tolist(), strict=True)
            ]  # fmt: skip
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
            obs, rewards, terminated, truncated, codes, state, steps, n_done, fo, fs, fsn = c.step(
                actions
            )
            dones = terminated | truncated
            infos = [
                {"x": r[0], "y": r[1], "alpha": r[2], "beta": r[3], "steps": s,
                 "outcome": "running", "TimeLimit.truncated": False}
                for r, s in zip(state.tolist(), steps.tolist(), strict=True)
            ]  # fmt: skip
            for i in np.flatnonzero(dones).tolist() if n_done else ():
                reset_info = infos[i]
                del reset_info["TimeLimit.truncated"]
                self.reset_infos[i] = reset_info
                x, y, a, b = fs[i].tolist()
                code = int(codes[i])
                infos[i] = {
                    "x": x, "y": y, "alpha": a, "beta": b,
                    "steps": int(fsn[i]), "outcome": OUTCOMES[code],
                    "is_success": code == _DOCKED,
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "terminal_observation": fo[i].copy(),
                }  # fmt: skip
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
                "kwargs": dict(self._kwargs, num_envs=self.num_envs),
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

    TruckTrailerVecEnv.__module__ = __name__
    TruckTrailerVecEnv.__qualname__ = "TruckTrailerVecEnv"
    return TruckTrailerVecEnv
