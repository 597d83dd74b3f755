"""The task's configuration: physical parameters, tolerances, limits, action modes and the
validation of every argument and state, in the paper's units (lengths, degrees).

The numbers the Rust core also knows (its defaults, limits and names) are read from
``truck_env._core`` here, so each has one home. See ``docs/architecture.md``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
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


def _params(params: Params | Mapping[str, float] | None) -> Params:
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
        _choice(name, start, tuple(START_BOXES))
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


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}: allowed {', '.join(map(repr, allowed))}")
    return value


def make_config(
    *,
    dynamics: str = "paper",
    params: Params | Mapping[str, float] | None = None,
    tolerance: str = "standard",
    tol_x: float | None = None,
    tol_alpha: float | None = None,
    max_episode_steps: int | None = None,
    y_max: float = 300.0,
    start: Any = "random",
    randomize: Any = None,
    obs_noise: Any = None,
    steer_rate: Any = None,
) -> _core.TaskConfig:
    """Validates the task arguments and builds the core's configuration
    (``max_episode_steps=None``: the default limit, 1000; the options as
    ``TruckTrailerEnv`` takes them)."""
    _choice("dynamics", dynamics, DYNAMICS)
    _choice("tolerance", tolerance, tuple(TOLERANCES))
    p = _params(params)
    tx, ta = TOLERANCES[tolerance]
    tx = tx if tol_x is None else _number("tol_x", tol_x)
    ta = ta if tol_alpha is None else _number("tol_alpha", tol_alpha)
    if max_episode_steps is None:
        max_episode_steps = DEFAULT_MAX_EPISODE_STEPS
    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int | np.integer):
        raise TypeError(
            f"max_episode_steps must be an integer, got {type(max_episode_steps).__name__}"
        )
    sx, sy, sa, sb = parse_start(start)
    rnd = parse_randomize(randomize) or {}
    noise = parse_obs_noise(obs_noise) or (0.0, 0.0, 0.0, 0.0)
    return _core.TaskConfig(
        reset_x=sx,
        reset_y=sy,
        reset_alpha=sa,
        reset_beta=sb,
        randomize_v=rnd.get("v"),
        randomize_cab_length=rnd.get("cab_length"),
        randomize_trailer_length=rnd.get("trailer_length"),
        obs_noise=noise,
        steer_rate=parse_steer_rate(steer_rate),
        dynamics=dynamics,
        v=_number("params.v", p.v),
        cab_length=_number("params.cab_length", p.cab_length),
        trailer_length=_number("params.trailer_length", p.trailer_length),
        tol_x=tx,
        tol_alpha=ta,
        max_episode_steps=int(max_episode_steps),
        y_max=_number("y_max", y_max),
    )


def task_kwargs(
    *,
    action_mode: str,
    dynamics: str,
    params: Params | Mapping[str, float] | None,
    tolerance: str,
    tol_x: float | None,
    tol_alpha: float | None,
    max_episode_steps: int | None,
    y_max: float,
    flc_c: Any,
    start: Any = "random",
    randomize: Any = None,
    obs_noise: Any = None,
    steer_rate: Any = None,
) -> dict[str, Any]:
    """The task arguments shared by the single and vector envs, checked and in a picklable
    form: ``params`` as a dict, ``flc_c`` as FLL text (or None), ``start`` as its name or a
    dict of pairs, ``randomize`` as a dict of pairs (or None), ``obs_noise`` as 4 sigmas (or
    None), ``steer_rate`` as a float (or None)."""
    _choice("action_mode", action_mode, ACTION_MODES)
    if flc_c is not None:
        from truck_env.fuzzy import as_controller

        flc_c = as_controller(flc_c, "flc_c").to_fll()
    return dict(
        action_mode=action_mode,
        dynamics=dynamics,
        params=asdict(_params(params)),
        tolerance=tolerance,
        tol_x=tol_x,
        tol_alpha=tol_alpha,
        max_episode_steps=max_episode_steps,
        y_max=y_max,
        flc_c=flc_c,
        start=start
        if isinstance(start, str)
        else dict(zip(STATE_NAMES, parse_start(start), strict=True)),
        randomize=parse_randomize(randomize),
        obs_noise=parse_obs_noise(obs_noise),
        steer_rate=parse_steer_rate(steer_rate),
    )


def config_from(kwargs: dict[str, Any]) -> _core.TaskConfig:
    """The core configuration for ``task_kwargs`` output."""
    return make_config(
        dynamics=kwargs["dynamics"],
        params=kwargs["params"],
        tolerance=kwargs["tolerance"],
        tol_x=kwargs["tol_x"],
        tol_alpha=kwargs["tol_alpha"],
        max_episode_steps=kwargs["max_episode_steps"],
        y_max=kwargs["y_max"],
        start=kwargs.get("start", "random"),
        randomize=kwargs.get("randomize"),
        obs_noise=kwargs.get("obs_noise"),
        steer_rate=kwargs.get("steer_rate"),
    )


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


def info_params(params: tuple[float, float, float]) -> dict[str, float]:
    """The episode's rig as ``info`` carries it when ``randomize`` is on."""
    v, cab, trailer = params
    return {"v": v, "cab_length": cab, "trailer_length": trailer}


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


def state_info(state: tuple[float, float, float, float]) -> dict[str, float]:
    x, y, alpha, beta = state
    return {"x": x, "y": y, "alpha": alpha, "beta": beta}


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
