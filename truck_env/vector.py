"""The natively batched vector environment over the Rust core's ``Batch``.

- ``TruckTrailerVectorEnv``: a ``gymnasium.vector.VectorEnv`` (``gymnasium.make_vec``'s
  ``vector_entry_point`` for ``truck_env/TruckTrailer-v0``).
- ``Core``: the batch, its seeding and buffers, shared with the Stable-Baselines3 adapter
  (``truck_env.integrations.sb3_vecenv.TruckTrailerVecEnv``).

Both step all N rigs in one call into Rust, which writes into numpy arrays, releases the GIL
and, for large N, splits the work across threads. See ``docs/architecture.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from truck_env import _core
from truck_env.config import (
    OBS_BOUND,
    OUTCOMES,
    Params,
    TaskSpec,
    as_flag,
    choice,
    parse_start,
    parse_state,
    reset_options,
    spec_with_limit,
)

__all__ = ["Core", "TruckTrailerVectorEnv", "core_seed", "core_seeds"]

DOCKED = OUTCOMES.index("docked")


def core_seed(seed: int) -> int:
    """The core RNG seed that ``TruckTrailerEnv().reset(seed=seed)`` gives its episode:
    ``gymnasium.utils.seeding.np_random(seed)[0].integers(0, 2**63)``."""
    return core_seeds([seed])[0]


def core_seeds(seeds: Sequence[int]) -> list[int]:
    """``core_seed`` of each seed; computed in Rust (numpy's SeedSequence and PCG64, bit for
    bit) for seeds in [0, 2**64), through Gymnasium otherwise (which rejects negative ones)."""
    seeds = [int(s) for s in seeds]
    try:
        return _core.core_seeds(seeds).tolist()
    except OverflowError:
        return [int(seeding.np_random(s)[0].integers(0, 2**63)) for s in seeds]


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


class Core:
    """Shared plumbing of both adapters: the core batch, its buffers and seeding."""

    def __init__(self, num_envs: int, autoreset: AutoresetMode, task: TaskSpec):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise TypeError(f"num_envs must be an integer, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"invalid num_envs = {num_envs}: allowed an integer >= 1")
        self.n = n = int(num_envs)
        self.task = task
        self.config = task.config
        #: ``randomize`` is on: infos carry each sub-env's rig (``params()``).
        self.randomized = self.config.randomized
        mode = "same_step" if autoreset == AutoresetMode.SAME_STEP else "next_step"
        self.same_step = autoreset == AutoresetMode.SAME_STEP
        self.batch = _core.Batch(self.config, n, task.action_mode, mode, task.flc_c)
        self.seeded = False
        self.started = False
        self.all_true = _readonly(np.ones(n, dtype=np.bool_))
        self.running = _readonly(np.full(n, "running", dtype=object))
        #: ``outcome_code`` and ``is_success`` of a step in which no episode is over.
        self.no_codes = _readonly(np.zeros(n, dtype=np.uint8))
        self.no_success = _readonly(np.zeros(n, dtype=np.bool_))
        self.paths: _Paths | None = None

    def track_paths(self) -> None:
        """Keep every sub-env's path in its current episode, for rendering."""
        self.paths = _Paths(self.n, self.same_step)

    def seed_all(self, seeds: Sequence[int]) -> None:
        self.batch.seed(core_seeds(seeds))
        self.seeded = True

    def reset(self, states: np.ndarray | None, start: Any = None):
        """Resets every sub-env: to ``states`` if given, else drawn from the box ``start``
        (``parse_start``'s tuple, these episodes only) if given, else from the configured
        box."""
        n = self.n
        obs = np.empty((n, 4), dtype=np.float32)
        state = np.empty((n, 4), dtype=np.float64)
        steps = np.empty(n, dtype=np.int64)
        self.batch.reset(obs, state, steps, states=states, start=start)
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
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged sequences
            a = None
        if a is None or a.dtype.kind not in "fiu":  # numbers only, as the single env
            raise TypeError(f"actions must be a float array, got {actions!r}")
        if a.ndim == 0:  # before ascontiguousarray, which would make it (1,)
            raise TypeError(
                f"actions must have shape ({self.n}, 1) or ({self.n},), one per sub-env, got "
                f"the scalar {actions!r}"
            )
        return self.batch.step_alloc(np.ascontiguousarray(a, dtype=np.float64))

    def params(self) -> np.ndarray:
        """Each sub-env's rig in its current episode, ``(N, 3)``: v, cab_length,
        trailer_length."""
        return self.batch.params()

    def frame(self, i: int) -> np.ndarray:
        """Sub-env ``i`` drawn as ``TruckTrailerEnv.render`` draws it (with its path in the
        current episode when paths are tracked)."""
        from truck_env.render import render_rgb

        s = self.batch.states()[i]
        path = self.paths.of(i) if self.paths is not None else np.zeros((0, 2))
        return render_rgb(
            tuple(float(v) for v in s),
            Params(*(float(v) for v in self.batch.params()[i])),
            path,
            y_max=self.config.y_max,
            x_limit=self.config.x_limit,
            tol_x=self.config.tol_x,
        )

    def outcome_infos(self, codes: np.ndarray, ended_only: bool = False):
        """``(names, is_success, ended)`` of a step's outcome codes, made in Rust in one pass:
        the names as an object array that no other code holds (``OUTCOMES[code]`` per
        sub-env; with ``ended_only``, ``None`` where no episode ended; without it, one of the
        last two such arrays refilled in place once every reference to it is gone, so what a
        caller keeps never changes), then fresh bool arrays of the sub-envs that docked and
        of those whose episode ended in this step, both ``None`` when none did."""
        return self.batch.outcome_infos(codes, ended_only)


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
    ``TruckTrailerEnv``, with the same meaning and validation: the task, a ``TaskSpec``
    (``task``, second positional) or its keyword arguments (``action_mode``, ``dynamics``,
    ``params``, ..., the options), ``render_mode`` and ``outcome_name``. ``envs.task`` is the
    task.

    ## Options

    ``start``, ``randomize``, ``obs_noise`` and ``steer_rate`` act on every sub-env as on a
    ``TruckTrailerEnv``, drawn from each sub-env's own generators, so sub-env ``i`` is still
    the single env seeded alike, bit for bit. With ``randomize``, ``obs_noise`` or
    ``steer_rate`` on, the core steps every sub-env with its scalar code (the vectorised pass
    serves the batches without them; the threads serve both).
    ``reset(options={"start": box})`` draws the new episode of **every** sub-env from ``box``
    (Gymnasium style: ``reset`` resets all sub-envs); the autoresets that follow draw from the
    constructor's ``start`` again.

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
    ``(4,)`` state for all, ``(x, y, alpha, beta)`` in degrees; ``reset(options={"start":
    box})`` draws every sub-env's new episode from ``box`` (see Options); not both.

    ## Autoreset (Gymnasium 1.x; ``metadata["autoreset_mode"]``)

    - ``NEXT_STEP``: a sub-env whose episode ended in step t is reset by step t + 1, whose
      action for it is ignored; that step returns the new episode's first observation, reward
      0, ``terminated = truncated = False`` and the reset's info.
    - ``SAME_STEP``: a sub-env whose episode ends is reset within the same step: the returned
      observation and info are the new episode's; ``infos["final_obs"]`` (an object array,
      ``None`` elsewhere) and ``infos["final_info"]`` (a dict of arrays) hold the terminal
      observation and info, masked by ``infos["_final_obs"]`` and ``infos["_final_info"]``.

    ## Infos

    A dict of arrays, each with its boolean mask ``_key``, as ``SyncVectorEnv`` builds them
    from ``TruckTrailerEnv``'s infos (see its ## Info): the same keys in every step and reset,
    each for every sub-env (masks all true): ``x``, ``y``, ``alpha``, ``beta`` (float64,
    degrees), ``steps`` (int64), ``outcome`` (object array of names; left out, in
    ``final_info`` too, with ``outcome_name=False``), ``outcome_code`` (uint8,
    the names' indices in ``truck_env.config.OUTCOMES``), ``is_success`` (bool: the sub-envs
    that docked in this step); with ``randomize``, ``v``, ``cab_length`` and
    ``trailer_length`` (float64, each sub-env's rig in its current episode; in ``final_info``
    the ended episode's). In NEXT_STEP a sub-env's outcome is that of the step (its episode's
    ending in the step that ends it); in SAME_STEP every sub-env is in a running episode (one
    that ended is already in its next), so ``outcome`` is ``"running"``, ``outcome_code`` 0
    and ``is_success`` False throughout, and the ended episodes' outcomes are in
    ``final_info`` (``outcome``, ``outcome_code``, ``is_success``, masked by
    ``final_info["_outcome"]``). Masks that are all true are shared read-only arrays, and so
    are the arrays that are the same in every step (SAME_STEP's ``outcome``,
    ``outcome_code`` and ``is_success``; ``is_success`` in a NEXT_STEP step where no episode
    ended); every other array is new in each step (a reference kept from one step is not
    changed by later ones). The names equal ``truck_env.config.OUTCOMES``' strings (compare
    them with ``==``: they need not be the same objects).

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
        task: TaskSpec | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        *,
        outcome_name: bool = True,
        **kwargs: Any,
    ):
        self._spec = None
        self._outcome_name = as_flag("outcome_name", outcome_name)
        autoreset = _autoreset_mode(autoreset_mode)
        if render_mode is not None:
            choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self._c = Core(num_envs, autoreset, TaskSpec.of(task, **kwargs))
        #: The task every sub-env runs (``truck_env.config.TaskSpec``).
        self.task = self._c.task
        self.metadata = {**type(self).metadata, "autoreset_mode": autoreset}
        self.num_envs = self._c.n
        self.action_mode = self.task.action_mode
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
        return self.task.rig

    @property
    def max_episode_steps(self) -> int:
        return self.config.max_episode_steps

    @property
    def spec(self):
        """The ``EnvSpec`` that ``gymnasium.make_vec`` set, its ``max_episode_steps`` this env's
        own step limit (``make_vec`` leaves the registered 1000 there whatever the limit)."""
        return spec_with_limit(self._spec, self.config.max_episode_steps)

    @spec.setter
    def spec(self, value) -> None:
        self._spec = value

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

    def _infos(self, state, steps, outcome, codes, success) -> dict:
        t = state.T
        m = self._c.all_true
        infos = {
            "x": t[0], "_x": m, "y": t[1], "_y": m,
            "alpha": t[2], "_alpha": m, "beta": t[3], "_beta": m,
            "steps": steps, "_steps": m, "outcome": outcome, "_outcome": m,
            "outcome_code": codes, "_outcome_code": m, "is_success": success, "_is_success": m,
        }  # fmt: skip
        if not self._outcome_name:
            del infos["outcome"], infos["_outcome"]
        if self._c.randomized:
            p = self._c.params().T
            infos.update({
                "v": p[0], "_v": m, "cab_length": p[1], "_cab_length": m,
                "trailer_length": p[2], "_trailer_length": m,
            })  # fmt: skip
        return infos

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
        opts = reset_options(options)
        states = _parse_states(opts["state"], c.n) if "state" in opts else None
        start = parse_start(opts["start"], name="options.start") if "start" in opts else None
        obs, state, steps = c.reset(states, start)
        codes, success = np.zeros(c.n, dtype=np.uint8), np.zeros(c.n, dtype=np.bool_)
        return obs, self._infos(state, steps, c.running.copy(), codes, success)

    def step(self, actions):
        c = self._c
        if not c.started:
            raise RuntimeError("call reset() before step()")
        # The rigs of the episodes this step ends (SAME_STEP's final_info) are the ones before.
        before = c.params() if c.randomized and c.same_step else None
        obs, rewards, terminated, truncated, codes, state, steps, n_done, fo, fs, fsn = c.step(
            actions
        )
        if c.same_step:
            # Every sub-env is in a running episode (those that ended, in their next one).
            infos = self._infos(state, steps, c.running, c.no_codes, c.no_success)
            if n_done:
                infos.update(self._final(codes, fo, fs, fsn, before))
        else:
            names, success, _ = c.outcome_infos(codes)
            infos = self._infos(
                state, steps, names, codes, c.no_success if success is None else success
            )
        return obs, rewards, terminated, truncated, infos

    def _final(self, codes, final_obs_rows, final_state_rows, final_steps_rows, params=None):
        """SAME_STEP's ``final_obs``/``final_info`` of the sub-envs that ``codes`` says ended.
        The core's ``final_*`` arrays are zero except in their rows, so they are used as they
        are (``final_info``'s arrays are views of them)."""
        names, success, done = self._c.outcome_infos(codes, ended_only=True)
        idx = np.flatnonzero(done)
        final_obs = np.empty(self._c.n, dtype=object)  # all None (numpy fills object arrays so)
        # One fresh (4,) row per ended sub-env, made in C (no Python loop over them).
        final_obs[idx] = np.fromiter(final_obs_rows[idx], dtype=object, count=len(idx))
        fs = final_state_rows.T
        mask = done
        final_info = {
            "x": fs[0], "_x": mask, "y": fs[1], "_y": mask,
            "alpha": fs[2], "_alpha": mask, "beta": fs[3], "_beta": mask,
            "steps": final_steps_rows, "_steps": mask, "outcome": names, "_outcome": mask,
            "outcome_code": codes, "_outcome_code": mask, "is_success": success,
            "_is_success": mask,
        }  # fmt: skip
        if not self._outcome_name:
            del final_info["outcome"], final_info["_outcome"]
        if params is not None:
            p = np.zeros((3, self._c.n), dtype=np.float64)
            p[:, idx] = params[idx].T
            final_info.update({
                "v": p[0], "_v": mask, "cab_length": p[1], "_cab_length": mask,
                "trailer_length": p[2], "_trailer_length": mask,
            })  # fmt: skip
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

    # Pickling and deepcopy: the task and the constructor's other arguments, the RNG and the
    # core's snapshot.
    def __getstate__(self):
        return {
            "kwargs": {
                "num_envs": self.num_envs,
                "task": self.task,
                "render_mode": self.render_mode,
                "autoreset_mode": self.autoreset_mode,
                "outcome_name": self._outcome_name,
            },
            "np_random": self._np_random,
            "np_random_seed": getattr(self, "_np_random_seed", None),
            "seeded": self._c.seeded,
            "started": self._c.started,
            "snapshot": self._c.batch.snapshot(),
            "spec": self._spec,
            "paths": self._c.paths,
        }

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        self._np_random = state["np_random"]
        self._np_random_seed = state["np_random_seed"]
        self._c.seeded = state["seeded"]
        self._c.started = state["started"]
        self._c.batch.restore(state["snapshot"])
        self._spec = state["spec"]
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
