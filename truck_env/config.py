"""The task's configuration: physical parameters, tolerances, limits, action modes and the
validation of every argument and state, in the paper's units (lengths, degrees).

The numbers the Rust core also knows (its defaults, limits and names) are read from
``truck_env._core`` here, so each has one home. See ``docs/architecture.md``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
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
) -> _core.TaskConfig:
    """Validates the task arguments and builds the core's configuration
    (``max_episode_steps=None``: the default limit, 1000)."""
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
    return _core.TaskConfig(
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
) -> dict[str, Any]:
    """The task arguments shared by the single and vector envs, checked and in a picklable
    form: ``params`` as a dict, ``flc_c`` as FLL text (or None)."""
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
    )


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
