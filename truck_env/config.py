"""The task's configuration: physical parameters, tolerances, limits, action modes and the
validation of every argument and state, in the paper's units (lengths, degrees).

The numbers the Rust core also knows (its defaults, limits and names) are read from
``truck_env._core`` here, so each has one home. See ``docs/architecture.md``.
"""

from __future__ import annotations

import copy
import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from truck_env import _core

ACTION_MODES = ("steer", "setpoint", "hitch", "residual")


DYNAMICS = ("paper", "kinematic")


#: Docking tolerance presets: name -> (|x|, |alpha| in degrees), the core's.
TOLERANCES: dict[str, tuple[float, float]] = dict(_core.TOLERANCES)


MAX_ANGLE_DEG = float(_core.MAX_ANGLE_DEG)


OBS_BOUND = float(_core.OBS_BOUND)


DEFAULT_MAX_EPISODE_STEPS = _core.TaskConfig().max_episode_steps
ENV_ID = "truck_env/TruckTrailer-v0"
#: Registered variants of ``ENV_ID`` with the task's mode and dynamics as defaults (the RL Zoo
#: keys its hyperparameter files by env id, one entry per id: ``hyperparams/*.yml``).
ENV_VARIANTS = {
    "truck_env/TruckTrailerSetpoint-v0": {"action_mode": "setpoint", "dynamics": "paper"},
    "truck_env/TruckTrailerSetpointKinematic-v0": {
        "action_mode": "setpoint",
        "dynamics": "kinematic",
    },
    "truck_env/TruckTrailerSteer-v0": {"action_mode": "steer", "dynamics": "paper"},
}
STATE_NAMES = ("x", "y", "alpha", "beta")
#: Outcome names by the core's outcome code (``_core.Batch.outcomes()``): 0 is a running episode.
OUTCOMES: tuple[str, ...] = tuple(_core.OUTCOMES)
#: ``info["outcome_code"]`` of each outcome name: its index in ``OUTCOMES``, a ``numpy.uint8``
#: (the core's outcome codes), so ``OUTCOMES[info["outcome_code"]] == info["outcome"]``.
OUTCOME_CODES: dict[str, np.uint8] = {name: np.uint8(i) for i, name in enumerate(OUTCOMES)}
MAX_ALPHA_DEG = 180.0  # alpha is wrapped to (-180, 180]


@dataclass(frozen=True)
class Params:
    """Physical parameters of the rig, in the paper's units (Table 1).

    ``v``: distance the steering wheel moves per step; ``cab_length``: L_C;
    ``trailer_length``: L_T. Defaults are the paper's Figs 9 to 11.
    """

    v: float = 1.0
    cab_length: float = 2.0
    trailer_length: float = 8.0


def as_params(params: Params | Mapping[str, float] | None) -> Params:
    if params is None:
        return Params()
    if isinstance(params, Params):
        return params
    if isinstance(params, Mapping):
        allowed = set(Params.__dataclass_fields__)
        unknown = set(params) - allowed
        if unknown:
            raise ValueError(
                f"unknown params {sorted(unknown)}: allowed keys are {sorted(allowed)}"
            )
        return Params(**params)
    raise TypeError(f"params must be a Params, a mapping or None, got {type(params).__name__}")


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    return float(value)


#: The named start boxes: name -> ``(x, y, alpha, beta)``, each ``(lo, hi)`` (degrees), the
#: core's ``ResetRange::RANDOM`` and ``ResetRange::HARD``.
START_BOXES: dict[str, tuple[tuple[float, float], ...]] = {
    name: tuple(tuple(map(float, r)) for r in box) for name, box in _core.RESET_RANGES.items()
}
#: The rig parameters that ``randomize`` may draw per episode.
RANDOMIZABLE = ("v", "cab_length", "trailer_length")

StartBox = tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]]


def _interval(name: str, value: Any) -> tuple[float, float]:
    """``(lo, hi)`` from a 2-sequence of numbers (the core checks the ranges)."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise TypeError(f"{name} must be a pair (lo, hi) of numbers, got {value!r}")
    if len(value) != 2:
        raise ValueError(f"{name} must be a pair (lo, hi), got {len(value)} values")
    lo, hi = (_number(name, v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"invalid {name} = ({lo}, {hi}): allowed finite bounds")
    if lo > hi:
        raise ValueError(f"invalid {name} = ({lo}, {hi}): allowed lo <= hi")
    return lo, hi


def parse_start(start: Any, *, name: str = "start") -> StartBox:
    """The start box of ``start``: ``"random"`` (the default box), ``"hard"`` (the hard suite's)
    or a mapping ``{"x": (lo, hi), "y": ..., "alpha": ..., "beta": ...}`` in degrees, missing
    keys taking the ``"random"`` box's interval. Raises ``TypeError`` or ``ValueError`` naming
    the problem (the core checks the box against the workspace)."""
    if isinstance(start, str):
        choice(name, start, tuple(START_BOXES))
        return START_BOXES[start]
    if not isinstance(start, Mapping):
        raise TypeError(
            f"{name} must be 'random', 'hard' or a mapping of (lo, hi) per x, y, alpha, beta, "
            f"got {type(start).__name__}"
        )
    unknown = set(start) - set(STATE_NAMES)
    if unknown:
        raise ValueError(
            f"unknown {name} keys {sorted(map(str, unknown))}: allowed {list(STATE_NAMES)}"
        )
    base = START_BOXES["random"]
    return tuple(
        _interval(f"{name}.{k}", start[k]) if k in start else base[i]
        for i, k in enumerate(STATE_NAMES)
    )


def parse_randomize(randomize: Any) -> dict[str, tuple[float, float]] | None:
    """``{"v"?, "cab_length"?, "trailer_length"?: (lo, hi)}`` or None (the core checks
    ``0 < lo`` and ``v <= cab_length`` for every draw)."""
    if randomize is None:
        return None
    if not isinstance(randomize, Mapping):
        raise TypeError(
            "randomize must be None or a mapping of (lo, hi) per v, cab_length, "
            f"trailer_length, got {type(randomize).__name__}"
        )
    unknown = set(randomize) - set(RANDOMIZABLE)
    if unknown:
        raise ValueError(
            f"unknown randomize keys {sorted(map(str, unknown))}: allowed {list(RANDOMIZABLE)}"
        )
    out = {k: _interval(f"randomize.{k}", randomize[k]) for k in RANDOMIZABLE if k in randomize}
    return out or None


def parse_obs_noise(obs_noise: Any) -> tuple[float, float, float, float] | None:
    """The noise sigmas ``(x, y, alpha, beta)`` (state units: lengths, degrees) of a number
    (all four), a 4-sequence or a mapping by state name (missing: 0); None when all are 0."""
    if obs_noise is None:
        return None
    if isinstance(obs_noise, Mapping):
        unknown = set(obs_noise) - set(STATE_NAMES)
        if unknown:
            raise ValueError(
                f"unknown obs_noise keys {sorted(map(str, unknown))}: allowed {list(STATE_NAMES)}"
            )
        sig = tuple(_number(f"obs_noise.{k}", obs_noise.get(k, 0.0)) for k in STATE_NAMES)
    elif isinstance(obs_noise, int | float | np.integer | np.floating) and not isinstance(
        obs_noise, bool
    ):
        sig = (float(obs_noise),) * 4
    elif isinstance(obs_noise, Sequence | np.ndarray) and not isinstance(obs_noise, str | bytes):
        if len(obs_noise) != 4:
            raise ValueError(
                f"obs_noise must have 4 sigmas (x, y, alpha, beta), got {len(obs_noise)}"
            )
        sig = tuple(
            _number(f"obs_noise.{k}", v) for k, v in zip(STATE_NAMES, obs_noise, strict=True)
        )
    else:
        raise TypeError(
            "obs_noise must be a number, a sequence of 4 or a mapping by x, y, alpha, beta, "
            f"got {type(obs_noise).__name__}"
        )
    for k, v in zip(STATE_NAMES, sig, strict=True):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"invalid obs_noise {k} = {v}: allowed a finite number >= 0")
    return sig if any(sig) else None


def parse_steer_rate(steer_rate: Any) -> float | None:
    """The steering rate limit in degrees per step (None: unlimited; else finite > 0)."""
    if steer_rate is None:
        return None
    v = _number("steer_rate", steer_rate)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"invalid steer_rate = {v}: allowed a finite number > 0 or None")
    return v


def choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}: allowed {', '.join(map(repr, allowed))}")
    return value


def as_flag(name: str, value: Any) -> bool:
    """A bool argument (numpy's bool too); anything else raises ``TypeError`` naming it."""
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _start_option(start: Any) -> tuple[Any, dict[str, Any]]:
    box = parse_start(start)
    kept = start if isinstance(start, str) else dict(zip(STATE_NAMES, box, strict=True))
    return kept, dict(zip(("reset_x", "reset_y", "reset_alpha", "reset_beta"), box, strict=True))


def _randomize_option(randomize: Any) -> tuple[Any, dict[str, Any]]:
    ranges = parse_randomize(randomize)
    return ranges, {f"randomize_{k}": (ranges or {}).get(k) for k in RANDOMIZABLE}


def _obs_noise_option(obs_noise: Any) -> tuple[Any, dict[str, Any]]:
    sigmas = parse_obs_noise(obs_noise)
    return sigmas, {"obs_noise": sigmas or (0.0, 0.0, 0.0, 0.0)}


def _steer_rate_option(steer_rate: Any) -> tuple[Any, dict[str, Any]]:
    rate = parse_steer_rate(steer_rate)
    return rate, {"steer_rate": rate}


#: The env options whose Python forms are not the core's (``TruckTrailerEnv``'s docstring):
#: name -> the option's value as a ``TaskSpec`` keeps it (picklable) and its ``_core.TaskConfig``
#: keywords. Any other keyword of ``_core.TaskConfig`` but ``_NOT_OPTIONS`` is an option too,
#: kept and passed to the core as it is (the core validates it): a new option needs no code here.
OPTION_FORMS = {
    "start": _start_option,
    "randomize": _randomize_option,
    "obs_noise": _obs_noise_option,
    "steer_rate": _steer_rate_option,
}
#: The core's keywords that ``TaskSpec``'s fields and ``OPTION_FORMS`` set, and the rig's fixed
#: limits (``x_limit``, ``jackknife``): not options.
_NOT_OPTIONS = frozenset(
    {
        "dynamics", "v", "cab_length", "trailer_length", "tol_x", "tol_alpha",
        "max_episode_steps", "y_max", "x_limit", "jackknife", "reset_x", "reset_y",
        "reset_alpha", "reset_beta", "randomize_v", "randomize_cab_length",
        "randomize_trailer_length",
    }
)  # fmt: skip
#: Every env option's name: ``OPTION_FORMS``' and the core's other keywords.
OPTIONS: tuple[str, ...] = (*OPTION_FORMS, *(
    k for k in inspect.signature(_core.TaskConfig).parameters
    if k not in _NOT_OPTIONS and k not in OPTION_FORMS
))  # fmt: skip


@dataclass(frozen=True)
class TaskSpec:
    """The task: every argument of ``TruckTrailerEnv`` but ``render_mode`` (its docstring is
    the reference), parsed and validated once, when it is made; the envs, the SB3 adapter and
    the evaluation runners take it as it is (``TruckTrailerEnv(task)``,
    ``TruckTrailerVectorEnv(n, task)``, ``evaluate(policies, suite, task)``), and their keyword
    arguments build one with ``TaskSpec.of``. Frozen and picklable; ``config`` is the core's
    ``_core.TaskConfig`` of it.

    ``options`` holds the env options that are set (``start``, ``randomize``, ``obs_noise``,
    ``steer_rate`` and any other keyword ``_core.TaskConfig`` takes; ``OPTIONS`` names them),
    each in the form it is kept in: ``start`` its name or a dict of ``(lo, hi)`` per state
    name, ``randomize`` a dict of ``(lo, hi)``, ``obs_noise`` 4 sigmas, ``steer_rate`` a float;
    options set to None (or no noise) are left out. ``flc_c`` is kept as FLL text, ``params``
    as a ``Params`` (None: the default rig). Invalid values raise ``ValueError`` (``TypeError``
    for a wrong type) naming the field and its allowed range."""

    action_mode: str = "steer"
    dynamics: str = "paper"
    params: Params | None = None
    tolerance: str = "standard"
    tol_x: float | None = None
    tol_alpha: float | None = None
    max_episode_steps: int | None = None
    y_max: float = 300.0
    flc_c: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, task: TaskSpec | None = None, /, **kwargs: Any) -> TaskSpec:
        """The task of keyword arguments (``TruckTrailerEnv``'s, ``render_mode`` aside), or
        ``task`` with those given replaced (options merged; ``task`` itself if none is)."""
        if task is not None and not isinstance(task, TaskSpec):
            raise TypeError(f"task must be a TaskSpec or None, got {type(task).__name__}")
        if task is not None and not kwargs:
            return task
        named = {k: v for k, v in kwargs.items() if k in _FIELDS}
        options = {k: v for k, v in kwargs.items() if k not in _FIELDS}
        if task is not None:
            named = {**{k: getattr(task, k) for k in _FIELDS}, **named}
            options = {**task.options, **options}
        return cls(**named, options=options)

    def __post_init__(self) -> None:
        choice("action_mode", self.action_mode, ACTION_MODES)
        choice("dynamics", self.dynamics, DYNAMICS)
        choice("tolerance", self.tolerance, tuple(TOLERANCES))
        rig = as_params(self.params)
        tol_x, tol_alpha = TOLERANCES[self.tolerance]
        tol_x = tol_x if self.tol_x is None else _number("tol_x", self.tol_x)
        tol_alpha = tol_alpha if self.tol_alpha is None else _number("tol_alpha", self.tol_alpha)
        limit = self.max_episode_steps
        if limit is None:
            limit = DEFAULT_MAX_EPISODE_STEPS
        if isinstance(limit, bool) or not isinstance(limit, int | np.integer):
            raise TypeError(f"max_episode_steps must be an integer, got {type(limit).__name__}")
        core = {
            "dynamics": self.dynamics,
            "v": _number("params.v", rig.v),
            "cab_length": _number("params.cab_length", rig.cab_length),
            "trailer_length": _number("params.trailer_length", rig.trailer_length),
            "tol_x": tol_x,
            "tol_alpha": tol_alpha,
            "max_episode_steps": int(limit),
            "y_max": _number("y_max", self.y_max),
        }
        if not isinstance(self.options, Mapping):
            raise TypeError(f"options must be a mapping, got {type(self.options).__name__}")
        options = {}
        for name, value in self.options.items():
            if name not in OPTIONS:
                allowed = ", ".join(TASK_ARGUMENTS)
                # Python's own wording for an unknown keyword: wrappers that probe a
                # constructor (TorchRL's GymEnv with ``frameskip``) match on it and retry.
                raise TypeError(
                    f"got an unexpected keyword argument {name!r}: not a task argument "
                    f"(allowed {allowed})"
                )
            form = OPTION_FORMS.get(name)
            kept, keywords = form(value) if form else (value, {name: value})
            if kept is not None:
                options[name] = kept
                core.update(keywords)
        flc_c = self.flc_c
        if flc_c is not None:
            from truck_env.fuzzy import as_controller

            flc_c = as_controller(flc_c, "flc_c").to_fll()
        set_ = object.__setattr__
        set_(self, "params", None if self.params is None else rig)
        set_(self, "flc_c", flc_c)
        set_(self, "options", options)
        set_(self, "_core_kwargs", core)
        set_(self, "config", _core.TaskConfig(**core))

    def config_with_limit(self, max_episode_steps: int) -> _core.TaskConfig:
        """``config`` with another step limit (a ``TimeLimit``'s, which the env adopts)."""
        return _core.TaskConfig(**{**self._core_kwargs, "max_episode_steps": max_episode_steps})

    @property
    def rig(self) -> Params:
        """``params``, the default rig if None."""
        return Params() if self.params is None else self.params

    # Pickled as its fields (the core's config is rebuilt from them).
    def __getstate__(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in (*_FIELDS, "options")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state)


_FIELDS = tuple(f.name for f in fields(TaskSpec) if f.name != "options")
#: Every keyword argument of the task (``TaskSpec.of``'s): its fields, then the options.
TASK_ARGUMENTS: tuple[str, ...] = (*_FIELDS, *OPTIONS)


def make_config(**kwargs: Any) -> _core.TaskConfig:
    """The core's configuration of the task of ``kwargs`` (``TaskSpec.of``'s)."""
    return TaskSpec.of(**kwargs).config


def reset_options(options: Any, allowed: tuple[str, ...] = ("state", "start")) -> dict[str, Any]:
    """``reset``'s ``options`` checked: a mapping (or None) with keys among ``allowed``, and
    not both ``state`` and ``start``."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be a dict, got {type(options).__name__}")
    unknown = set(options) - set(allowed)
    if unknown:
        raise ValueError(
            f"unknown reset options {sorted(map(str, unknown))}: allowed {list(allowed)}"
        )
    if "state" in options and "start" in options:
        raise ValueError(
            "reset options 'state' and 'start' exclude each other: an exact state or a box"
        )
    return dict(options)


def info_params(params: tuple[float, float, float]) -> dict[str, np.float64]:
    """The episode's rig as ``info`` carries it when ``randomize`` is on (numpy scalars)."""
    v, cab, trailer = params
    return {
        "v": np.float64(v),
        "cab_length": np.float64(cab),
        "trailer_length": np.float64(trailer),
    }


def as_action(action: Any) -> float:
    """The scalar inside an action of shape (1,) (or a 0-d scalar); raises on anything else."""
    try:
        a = None if action is None else np.asarray(action)
    except (TypeError, ValueError):  # ragged sequences
        a = None
    if a is None or a.dtype.kind not in "fiu":  # floats and integers only
        raise TypeError(f"action must be a float array of shape (1,) in [-1, 1], got {action!r}")
    a = a.astype(np.float64, copy=False)
    if a.shape not in ((1,), ()):
        raise ValueError(f"action must have shape (1,), got shape {a.shape}")
    v = float(a.reshape(()))
    if not math.isfinite(v):
        raise ValueError(f"action must be finite, got {v}")
    return v


def parse_state(state: Any, *, prefix: str = "state.") -> tuple[float, float, float, float]:
    """``(x, y, alpha_deg, beta_deg)`` from a 4-sequence of numbers; raises ``TypeError`` or
    ``ValueError`` naming the problem (the core checks the ranges)."""
    try:
        values = tuple(state)
    except TypeError as e:
        raise TypeError(
            f"state must be a sequence (x, y, alpha, beta), got {type(state).__name__}"
        ) from e
    if len(values) != 4:
        raise ValueError(f"state must have 4 values (x, y, alpha, beta), got {len(values)}")
    return tuple(_number(f"{prefix}{n}", v) for n, v in zip(STATE_NAMES, values, strict=True))


def validate_state(values: Any) -> tuple[float, float, float, float]:
    """``(x, y, alpha, beta)`` as finite floats in the default workspace (``|x| <= 100``,
    ``0 < y <= 300``, ``|alpha| <= 180``, ``|beta| <= 90``), for states read from files;
    raises ``ValueError`` (only) saying what is wrong."""
    if isinstance(values, str):
        raise ValueError(f"expected 4 values x, y, alpha, beta, got {values!r}")
    try:
        x, y, alpha, beta = parse_state(_floats(values), prefix="")
    except TypeError as e:
        raise ValueError(str(e)) from None
    for name, v in zip(STATE_NAMES, (x, y, alpha, beta), strict=True):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    limits = _core.TaskConfig()
    if abs(x) > limits.x_limit:
        raise ValueError(f"x = {x:g} is outside the workspace: allowed |x| <= {limits.x_limit:g}")
    if not 0 < y <= limits.y_max:
        raise ValueError(f"y = {y:g} is outside the workspace: allowed 0 < y <= {limits.y_max:g}")
    if abs(alpha) > MAX_ALPHA_DEG:
        raise ValueError(f"alpha = {alpha:g} is out of range: allowed |alpha| <= 180")
    if abs(beta) > limits.jackknife:
        raise ValueError(f"beta = {beta:g} is out of range: allowed |beta| <= {limits.jackknife:g}")
    return x, y, alpha, beta


def _floats(values: Any) -> list[Any]:
    """The values of a state read from text, numbers parsed (so ``"1.5"`` is 1.5)."""
    try:
        vals = list(values)
    except TypeError:
        raise ValueError(f"expected 4 values x, y, alpha, beta, got {values!r}") from None
    out = []
    for name, v in zip(STATE_NAMES, vals, strict=False):
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                raise ValueError(f"{name} must be a number, got {v!r}") from None
        out.append(v)
    return out + vals[len(out) :]


def spec_with_limit(spec: Any, limit: int) -> Any:
    """``spec`` (a Gymnasium ``EnvSpec`` or None) with ``max_episode_steps`` the step limit in
    force: a copy when it says otherwise, so the envs' ``spec`` never lies about the limit."""
    if spec is None or spec.max_episode_steps == limit:
        return spec
    spec = copy.copy(spec)
    spec.max_episode_steps = limit
    return spec
