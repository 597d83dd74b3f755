"""The Gymnasium environment `truck_env/TruckTrailer-v0`, a thin layer over the Rust core."""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from truck_env import _core
from truck_env.config import (
    DEFAULT_MAX_EPISODE_STEPS,
    OBS_BOUND,
    Params,
    TaskSpec,
    as_action,
    as_flag,
    choice,
    parse_start,
    parse_state,
    reset_options,
    spec_with_limit,
)


class TruckTrailerEnv(gym.Env):
    """
    ## Description

    The truck-and-trailer backer-upper problem of Yurui Ming, "Truck-and-Trailer Backer-Upper
    problem using Cascaded Fuzzy Controllers": a cab pulls a trailer and always reverses at a
    constant speed; the task is to bring the centre of the trailer's rear to the dock at the
    origin, with the trailer square to it, by steering. The simulation is the paper's equations
    (2) to (7), stepped in Rust.

    Geometry: ``(x, y)`` is the centre of the trailer's rear, the dock is ``(0, 0)`` and the
    dock line is ``y = 0``. ``alpha`` is the angle from the +y axis to the trailer's heading
    (rear to hitch), positive towards +x; ``beta`` is the cab's angle relative to the trailer;
    ``theta`` is the steering angle relative to the cab, ``|theta| <= 30`` degrees. Reversing,
    a positive ``beta`` turns ``alpha`` positive and a positive ``theta`` raises ``beta``.
    The public API speaks degrees.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``, scaled to +-30 degrees. Its meaning depends on
    ``action_mode``:

    | action_mode  | the action is  | theta applied in the step                   |
    |--------------|----------------|---------------------------------------------|
    | ``steer``    | theta          | the action                                  |
    | ``setpoint`` | beta' (wanted) | ``FLC_C(beta' - beta)``, the inner loop     |
    | ``hitch``    | beta' (forced) | 0, after ``beta := beta'`` (FLC_T alone)    |
    | ``residual`` | a correction   | ``FLC_C(FLC_T(x, alpha) + action - beta)``  |

    In ``residual`` mode the setpoint is FLC_T's beta' plus the action (both in degrees, the
    sum clamped to +-30), so a zero action is the fuzzy baseline and learning starts from it.

    A finite action outside [-1, 1] is clipped; NaN or infinity raises ``ValueError``, as does
    any shape but ``(1,)`` (a 0-d scalar is also accepted).

    ## Observation Space

    ``Box(-2, 2, (4,), float32)``:

    | Num | Observation | Normalisation | Inside the workspace |
    |-----|-------------|---------------|----------------------|
    | 0 | x | ``x / 100`` | [-1, 1] |
    | 1 | y | ``2 y / y_max - 1`` | [-1, 1] |
    | 2 | alpha | ``alpha / 180`` (degrees) | [-1, 1] |
    | 3 | beta | ``beta / 90`` (degrees) | [-1, 1] |

    Values are clipped to [-2, 2]; only the terminal step can leave [-1, 1]. ``info`` carries
    the raw state in degrees.

    With ``obs_noise`` (sigmas ``(x, y, alpha, beta)`` in state units: lengths, degrees),
    every observation (those of ``reset`` and ``step``, the terminal one included) is that of
    the state plus independent Gaussian noise, ``N(0, sigma^2)`` per component, added before
    the normalisation above and then clipped to [-2, 2] (so the observation's sd is sigma over
    the normalisation's scale: 100, ``y_max / 2``, 180, 90). The noise comes from the core's
    own generator (ChaCha8 on a stream of its own, Box-Muller in plain IEEE arithmetic), seeded
    with the reset RNG, so a seed gives the same noise on every machine and noise changes
    neither the start states nor the dynamics. ``info`` keeps the true, noise-free state; the
    env's inner loops (FLC_C in ``setpoint``/``residual``, FLC_T in ``residual``) act on the
    true state too: only the agent's observation is noisy.

    ## Rewards

    Potential-based shaping plus a terminal bonus: ``r = phi(s') - phi(s) + bonus`` with
    ``phi(s) = -(hypot(x, y) / 100 + |x| / 10 + |alpha| / 90)`` (alpha in degrees; the last
    step is judged at the dock-line crossing). Bonus: docked +10, missed -5, jackknifed -10,
    out of bounds -10, truncated 0. The shaping telescopes to ``phi(end) - phi(start)``;
    ``phi <= 0`` and a docked end has ``phi > -0.45``, so every docked episode returns more
    than every other ending from the same start. The ``|x|`` term makes the lateral offset
    the first thing to fix (without it, PPO learns to back straight down and miss).

    ## Starting State

    Uniform over the ``start`` box, drawn by the core's RNG (ChaCha8), which is seeded from
    ``np_random`` on ``reset(seed=...)``. ``start="random"`` (the default): x in [-80, 80],
    y in [100, 200], alpha in [-60, 60], beta in [-30, 30] (degrees); ``start="hard"`` (the
    ``hard`` suite's box): x in [-100, 100], y in [40, 200], alpha in [-90, 90], beta in
    [-45, 45]; or a mapping ``{"x": (lo, hi), "y": ..., "alpha": ..., "beta": ...}`` (keys
    left out take the ``"random"`` box's interval). ``reset(options={"start": box})`` (the same
    forms) draws that one episode from ``box`` instead (curricula); later resets use the
    constructor's again. ``reset(options={"state": (x, y, alpha, beta)})`` starts from an exact
    state; a state or box must lie in the workspace (``|x| <= 100``, ``0 < y <= y_max``,
    ``|alpha| <= 180``, ``|beta| <= 90``). ``state`` and ``start`` exclude each other.

    With ``randomize``, each reset also draws the episode's rig (``v``, ``cab_length``,
    ``trailer_length``, each uniform in its range, from a generator of its own: the start
    states drawn for a seed are the same with or without it); ``info`` then carries the drawn
    ``v``, ``cab_length`` and ``trailer_length`` on every step.

    ## Episode End

    Terminated when the rear reaches ``y <= 0``, judged at the crossing (interpolated within the
    step; the final state is that crossing): **docked** if ``|x| <= tol_x`` and
    ``|alpha| <= tol_alpha``, else **missed**. Terminated as **jackknifed** if ``|beta| > 90``,
    or **out_of_bounds** if ``|x| > 100`` or ``y > y_max``. Truncated (**truncated**) at
    ``max_episode_steps`` (1000). ``info["outcome"]`` names it (``info["outcome_code"]`` is its
    code) and ``info["is_success"]`` says whether it docked (see Info).

    ## Info

    ``reset`` and every ``step`` return an ``info`` dict with the same keys (Minari's
    ``DataCollector(record_infos=True)`` needs that), each value but ``outcome`` a numpy
    value with a dtype (TorchRL's ``GymEnv`` and ``auto_register_info_dict`` read each
    value's dtype):

    | key | dtype | what it is |
    |-----|-------|------------|
    | ``x``, ``y`` | float64 | the trailer's rear (at the end: the dock-line crossing) |
    | ``alpha``, ``beta`` | float64 | trailer heading, cab angle; degrees |
    | ``steps`` | int64 | steps taken in this episode (0 at reset) |
    | ``outcome`` | str | ``"running"`` until the episode ends, then how it ended |
    | ``outcome_code`` | uint8 | the outcome's index in ``truck_env.config.OUTCOMES`` |
    | ``is_success`` | bool, 0-d | True on the step that docks, else False (reset included) |
    | ``v``, ``cab_length``, ``trailer_length`` | float64 | only with ``randomize``: the rig |

    The state is the true, noise-free one. The outcomes and their codes: 0 ``running``, 1
    ``docked``, 2 ``missed``, 3 ``jackknifed``, 4 ``out_of_bounds``, 5 ``truncated``
    (``OUTCOMES[info["outcome_code"]] == info["outcome"]``). ``is_success`` is
    Stable-Baselines3's key (``EvalCallback`` and ``Monitor`` read it at episode ends). With
    ``randomize`` the rig keys are in every info of the episode, reset included.

    ``is_success`` is a 0-d bool array (``np.array(True)``), not a numpy bool scalar:
    ``bool(info["is_success"])`` and ``if info["is_success"]:`` work as for a bool, and
    Gymnasium's ``SyncVectorEnv`` batches it into a bool array (a ``numpy.bool_`` would make an
    object array). ``outcome`` is the readable name, a ``str``; TorchRL's info readers take
    numbers only (a string gets a float spec and ``check_env_specs`` fails), so
    ``outcome_name=False`` leaves it out and ``outcome_code`` alone says the outcome. The
    vector env's infos carry the same keys as arrays (see ``TruckTrailerVectorEnv``); the
    Stable-Baselines3 adapter's are these dicts, plus SB3's own keys.

    ## Arguments

    ```python
    import gymnasium as gym
    import truck_env
    env = gym.make("truck_env/TruckTrailer-v0", action_mode="setpoint", dynamics="paper")
    task = truck_env.TaskSpec.of(action_mode="setpoint", obs_noise=0.5)  # the same, as a value
    env = truck_env.TruckTrailerEnv(task)
    ```

    - ``task``: a ``truck_env.TaskSpec`` (``truck_env.config``), every argument below but
      ``render_mode`` parsed and validated once, which ``env.task`` holds and the vector env,
      the SB3 adapter and the evaluation runners take as it is; keyword arguments given with
      it replace its values.
    - ``action_mode``: ``"steer"`` (default), ``"setpoint"``, ``"hitch"`` or ``"residual"``.
    - ``dynamics``: ``"paper"`` (equations 2 to 7 verbatim, default) or ``"kinematic"`` (beta is
      the true hitch angle: the trailer's own rotation is subtracted from it each step).
    - ``params``: ``Params`` or a mapping with ``v``, ``cab_length``, ``trailer_length``
      (defaults 1, 2, 8; ``0 < v <= cab_length``).
    - ``tolerance``: ``"standard"`` (3, 10 degrees) or ``"strict"`` (0.5, 2 degrees);
      ``tol_x`` and ``tol_alpha`` override it.
    - ``max_episode_steps``: the step limit, reported as outcome ``truncated`` with
      ``is_success`` False. ``None`` (the default): 1000, the registered
      ``spec.max_episode_steps``. However the limit is set, it means one thing: with
      ``gymnasium.make(ID, max_episode_steps=N)``, ``make_vec(..., max_episode_steps=N)`` in any
      vectorization mode, or a ``gymnasium.wrappers.TimeLimit(env, N)`` put on by hand, the env
      adopts N at ``reset()`` (the smallest N when several TimeLimits wrap it, and never more
      than an explicit ``max_episode_steps`` of its own), so the step at which the TimeLimit
      truncates is the env's own ``truncated`` ending. ``env.spec.max_episode_steps`` is the
      limit in force.
    - ``y_max``: top of the workspace (300).
    - ``start``: the start box, ``"random"`` (default), ``"hard"`` or a mapping of ``(lo, hi)``
      per ``x``, ``y``, ``alpha``, ``beta`` (degrees), inside the workspace with lo <= hi (see
      Starting State).
    - ``randomize``: per-episode uniform ranges of the rig (domain randomisation), a mapping
      with any of ``"v"``, ``"cab_length"``, ``"trailer_length"`` to ``(lo, hi)``, finite with
      ``0 < lo <= hi``; ``0 < v <= cab_length`` must hold for every draw (the largest ``v``
      at most the smallest cab length). Parameters not named keep ``params``'s value. The
      drawn values are in ``info`` (``"v"``, ``"cab_length"``, ``"trailer_length"``).
    - ``obs_noise``: Gaussian observation noise, sigma in state units (lengths, degrees): a
      number (the same for all four), a sequence of 4 ``(x, y, alpha, beta)`` or a mapping by
      those names (missing: 0); each finite and ``>= 0``; ``None`` or 0 (default): no noise.
    - ``steer_rate``: steering rate limit, degrees per step: the steering angle applied is
      clamped to within ``steer_rate`` of the previous step's applied angle (0 at an episode's
      start), after the action mode computed it (in ``setpoint`` and ``residual`` modes it
      limits FLC_C's output; ``hitch`` mode never steers). ``None`` (default): unlimited; else
      finite and ``> 0``.
    - ``render_mode``: ``None``, ``"rgb_array"`` (headless, numpy) or ``"human"`` (pygame-ce,
      the ``render`` extra).
    - ``outcome_name``: True (default): ``info`` has the readable ``outcome``; False: it is
      left out, so every info value is numeric (for TorchRL, see Info).
    - ``flc_c``: the inner loop of ``setpoint`` and ``residual`` modes: ``None`` (the shipped
      FLC_C), a ``truck_env.fuzzy.FuzzyController``, an FLL path or FLL text (one input, one
      output).

    The options (``start``, ``randomize``, ``obs_noise``, ``steer_rate``: ``TaskSpec.options``)
    are the core's ``_core.TaskConfig`` keywords: any other keyword it takes is an option too,
    passed to it as it is. Invalid arguments raise ``ValueError`` (or ``TypeError`` for a wrong
    type or an unknown argument) naming the field and its allowed range.

    ## Version History

    - v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: TaskSpec | None = None,
        render_mode: str | None = None,
        *,
        outcome_name: bool = True,
        **kwargs: Any,
    ):
        if render_mode is not None:
            choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self._outcome_name = as_flag("outcome_name", outcome_name)
        self._spec = None
        #: The task (``truck_env.config.TaskSpec``): ``task``, or the one ``kwargs`` make.
        self.task = TaskSpec.of(task, **kwargs)
        self.action_mode = self.task.action_mode
        self.render_mode = render_mode
        self._build()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(4,), dtype=np.float32)
        self._core_seeded = False
        self._human = None

    def _build(self, limit: int | None = None) -> None:
        task = self.task
        self.config = task.config if limit is None else task.config_with_limit(limit)
        self._core = _core.Episode(self.config, task.action_mode, task.flc_c)
        self._core.set_record_path(self.render_mode is not None)
        self._randomized = self.config.randomized

    def _follow_time_limit(self) -> None:
        """Adopts the step limit of the ``TimeLimit`` wrappers around this env (see the
        ``max_episode_steps`` argument), keeping the episode and the RNG as they are."""
        outer = _time_limit_around(self)
        own = self.task.max_episode_steps
        if outer is None:
            limit = DEFAULT_MAX_EPISODE_STEPS if own is None else own
        else:
            limit = outer if own is None else min(own, outer)
        if limit != self.config.max_episode_steps:
            snapshot = self._core.snapshot()
            self._build(limit)
            self._core.restore(snapshot)

    @property
    def params(self) -> Params:
        return self.task.rig

    @property
    def max_episode_steps(self) -> int:
        """The step limit in force (see the ``max_episode_steps`` argument)."""
        return self.config.max_episode_steps

    @property
    def spec(self):
        """The ``EnvSpec`` that ``gymnasium.make`` set, its ``max_episode_steps`` the limit in
        force (``make`` leaves it unset on the env itself)."""
        return spec_with_limit(self._spec, self.config.max_episode_steps)

    @spec.setter
    def spec(self, value) -> None:
        self._spec = value

    def _info(self) -> dict[str, Any]:
        """The step's ``info`` (see ## Info): the same keys at every step and reset, each a
        numpy scalar."""
        return self._core.info(self._outcome_name, self._randomized)  # made in Rust

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._follow_time_limit()
        if seed is not None or not self._core_seeded:
            self._core.seed(int(self.np_random.integers(0, 2**63)))
            self._core_seeded = True
        opts = reset_options(options)
        state = parse_state(opts["state"]) if "state" in opts else None
        start = parse_start(opts["start"], name="options.start") if "start" in opts else None
        obs = self._core.reset(state, start)
        if self.render_mode == "human":
            self.render()
        return obs, self._info()

    def step(self, action):
        obs, reward, terminated, truncated, _ = self._core.step(as_action(action))
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Set render_mode at initialization, e.g. gym.make("truck_env/TruckTrailer-v0", '
                'render_mode="rgb_array")'
            )
            return None
        from truck_env.render import HumanRenderer, render_rgb

        frame = render_rgb(
            self._core.state(),
            Params(*self._core.params()),
            self._core.path(),
            y_max=self.config.y_max,
            x_limit=self.config.x_limit,
            tol_x=self.config.tol_x,
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._human is None:
            self._human = HumanRenderer(frame.shape[1], frame.shape[0], self.metadata["render_fps"])
        self._human.show(frame)
        return None

    def close(self):
        if self._human is not None:
            self._human.close()
            self._human = None

    # Pickling and deepcopy: the task, the render mode, the RNGs and the core's snapshot.
    def __getstate__(self):
        return {
            "task": self.task,
            "render_mode": self.render_mode,
            "outcome_name": self._outcome_name,
            "np_random": self._np_random,
            "np_random_seed": getattr(self, "_np_random_seed", None),
            "core_seeded": self._core_seeded,
            "snapshot": self._core.snapshot(),
            "spec": self._spec,
            "max_episode_steps": self.config.max_episode_steps,
        }

    def __setstate__(self, state):
        self.__init__(state["task"], state["render_mode"], outcome_name=state["outcome_name"])
        if state["max_episode_steps"] != self.config.max_episode_steps:
            self._build(state["max_episode_steps"])
        self._np_random = state["np_random"]
        self._np_random_seed = state["np_random_seed"]
        self._core_seeded = state["core_seeded"]
        self._core.restore(state["snapshot"])
        self._spec = state["spec"]


def _time_limit_around(env: gym.Env) -> int | None:
    """The smallest ``max_episode_steps`` of the ``gymnasium.wrappers.TimeLimit`` wrappers of
    ``env`` whose ``reset`` is on the call stack (None if there is none).

    ``gymnasium.make(..., max_episode_steps=N)`` passes N to a TimeLimit, never to the env, and
    a wrapper is invisible from inside the env it wraps; the reset that reaches the env through
    the wrapper is the one place where both are in view."""
    limits = []
    frame = sys._getframe(2)
    for _ in range(_STACK_DEPTH):
        if frame is None:
            break
        if frame.f_code.co_name == "reset":
            wrapper = frame.f_locals.get("self")
            if isinstance(wrapper, TimeLimit) and wrapper.unwrapped is env:
                limits.append(int(wrapper._max_episode_steps))
        frame = frame.f_back
    return min(limits) if limits else None


_STACK_DEPTH = 64
