"""The policies on the core's controllers, with Stable-Baselines3's ``predict`` signature: the
fuzzy baselines (the cascade, FLC_T alone) and the reference planner.

- ``CascadedFuzzyPolicy``: FLC_T then FLC_C, outputs theta: for ``action_mode="steer"``.
- ``FLCTPolicy``: FLC_T alone, outputs beta': for ``"setpoint"`` (the env's inner FLC_C closes
  the loop, i.e. the paper's whole system) and ``"hitch"`` (the paper's "FLC_T alone" run).

``PlannerPolicy`` is the reference planner (``truck_core::planner``): a search over steering
sequences on the core's own step, for ``"steer"`` and ``"setpoint"``; it plans from the state
an observation encodes and follows the plan, planning afresh when it stops docking.

All take single observations of shape (4,) or batches (n, 4) and return actions of shape
(1,) or (n, 1), so anything that evaluates an SB3 model (``evaluate_policy``, a loop over
``model.predict``) evaluates them too. Inference runs in Rust. Each is also callable in the
two forms that tools built on SB3 call a policy function: ``policy(obs)`` returns the actions;
``policy(obs, state, episode_start)`` (imitation's ``rollout.rollout`` and
``generate_trajectories`` call a callable so, with ``state`` None and ``episode_start`` the
previous step's dones) returns ``(actions, state)``, as ``predict`` does.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from truck_env import _core
from truck_env.config import make_config
from truck_env.fuzzy import FuzzyController, as_controller

__all__ = ["CascadedFuzzyPolicy", "FLCTPolicy", "PlannerPolicy", "policy_for_mode"]

Source = FuzzyController | str | os.PathLike[str] | None

_UNSET = object()


def _call(policy, observation, state, episode_start):
    """``policy(obs)`` -> actions; ``policy(obs, state[, episode_start])`` -> ``(actions,
    state)``: the two call forms of a policy function (see the module docstring)."""
    if state is _UNSET and episode_start is _UNSET:
        return policy.predict(observation)[0]
    return policy.predict(
        observation,
        None if state is _UNSET else state,
        None if episode_start is _UNSET else episode_start,
    )


class _FuzzyPolicy:
    _output = "theta"
    modes: tuple[str, ...] = ()

    def __init__(self, flc_t: Source = None, flc_c: Source = None):
        self.flc_t = as_controller(flc_t, "flc_t")
        self.flc_c = as_controller(flc_c, "flc_c")
        self._core = _core.FuzzyPolicy(self.flc_t.engine, self.flc_c.engine)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's signature: returns ``(actions, state)``; the policy is stateless."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if obs.shape[-1:] != (4,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape (4,) or (n, 4), got {obs.shape}")
        actions = self._core.act(np.ascontiguousarray(obs.reshape(-1, 4)), self._output)
        return (actions[0] if single else actions), state

    def __call__(self, observation, state=_UNSET, episode_start=_UNSET):
        """``policy(obs)``: the actions; ``policy(obs, state, episode_start)``: ``(actions,
        state)``, as ``predict``."""
        return _call(self, observation, state, episode_start)

    def run_episodes(
        self,
        config: _core.TaskConfig,
        cases: np.ndarray,
        action_mode: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
        seeds: Sequence[int] | None = None,
    ):
        """Whole episodes of this policy in Rust, one from every case (``(n, 4)``, degrees):
        ``(outcome codes, steps, final states (n, 4), path lengths, paths or None)``, exactly
        what stepping a ``TruckTrailerVectorEnv`` with ``predict`` gives (see
        ``truck_env.benchmark.runner``). ``flc_c_fll``: the env's inner FLC_C (FLL text).
        ``seeds``: case i's core seed (its observation noise, its randomised rig), as
        ``Batch.seed``; None: 0 for all."""
        cases = np.ascontiguousarray(np.asarray(cases, dtype=np.float64).reshape(-1, 4))
        return self._core.run_episodes(
            config,
            cases,
            action_mode,
            self._output,
            flc_c_fll,
            record_paths,
            seeds=None if seeds is None else [int(s) for s in seeds],
        )

    def __reduce__(self):
        return (type(self), (self.flc_t, self.flc_c))


class CascadedFuzzyPolicy(_FuzzyPolicy):
    """The paper's cascade as a steering policy (``action_mode="steer"``):
    ``beta' = FLC_T(x, alpha)``, ``theta = FLC_C(beta' - beta)``."""

    _output = "theta"
    modes = ("steer",)


class FLCTPolicy(_FuzzyPolicy):
    """FLC_T as a setpoint policy: ``beta' = FLC_T(x, alpha)`` (``action_mode="setpoint"``
    or ``"hitch"``). ``flc_c`` is kept only so the pair travels together; the env's own inner
    loop does the steering."""

    _output = "beta"
    modes = ("setpoint", "hitch")


def policy_for_mode(mode: str, flc_t: Source = None, flc_c: Source = None) -> _FuzzyPolicy:
    """The fuzzy baseline that fits ``action_mode``."""
    if mode == "steer":
        return CascadedFuzzyPolicy(flc_t, flc_c)
    if mode in ("setpoint", "hitch"):
        return FLCTPolicy(flc_t, flc_c)
    raise ValueError(f"unknown action_mode {mode!r}: allowed 'steer', 'setpoint', 'hitch'")


class PlannerPolicy:
    """The reference planner as a policy (``action_mode`` ``"steer"`` or ``"setpoint"``).

    It must know the task the env runs: ``dynamics``, ``tolerance`` (or ``tol_x``,
    ``tol_alpha``), ``max_episode_steps`` and, in setpoint mode, the env's ``flc_c``. From each
    observation it recovers the state (to float32 precision), continues the plan it made for
    that env if the plan still docks from there (one rollout), and otherwise searches a new
    plan (the laws, then CEM with ``budget`` rollouts, seeded by ``seed``). It keeps the plans
    of the last call's observations: call ``reset()`` between unrelated runs (the same calls
    give the same actions, bit for bit). Actions are multiples of 1/16384.
    """

    def __init__(
        self,
        action_mode: str = "steer",
        *,
        dynamics: str = "paper",
        tolerance: str = "standard",
        tol_x: float | None = None,
        tol_alpha: float | None = None,
        max_episode_steps: int | None = None,
        flc_c: Source = None,
        seed: int = 0,
        budget: int = 20000,
    ):
        if action_mode not in ("steer", "setpoint"):
            raise ValueError(
                f"the planner supports action_mode 'steer' and 'setpoint', got {action_mode!r}"
            )
        for name, v in (("seed", seed), ("budget", budget)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise ValueError(f"invalid {name} = {v!r}: allowed an integer >= 0")
        self.modes = (action_mode,)
        self.action_mode = action_mode
        self._args = dict(
            action_mode=action_mode,
            dynamics=dynamics,
            tolerance=tolerance,
            tol_x=tol_x,
            tol_alpha=tol_alpha,
            max_episode_steps=max_episode_steps,
            flc_c=flc_c,
            seed=seed,
            budget=budget,
        )
        self.config = make_config(
            dynamics=dynamics,
            tolerance=tolerance,
            tol_x=tol_x,
            tol_alpha=tol_alpha,
            max_episode_steps=max_episode_steps,
        )
        fll = None if flc_c is None else as_controller(flc_c, "flc_c").engine.to_fll()
        self._core = _core.Planner(self.config, action_mode, fll, int(seed), int(budget))

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's signature: returns ``(actions, state)``. ``state`` is returned as given;
        ``episode_start`` is not needed (a row whose plan no longer docks from its
        observation, as a new episode's, is planned afresh)."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if obs.shape[-1:] != (4,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape (4,) or (n, 4), got {obs.shape}")
        actions = self._core.act(np.ascontiguousarray(obs.reshape(-1, 4)))
        return (actions[0] if single else actions), state

    def __call__(self, observation, state=_UNSET, episode_start=_UNSET):
        """``policy(obs)``: the actions; ``policy(obs, state, episode_start)``: ``(actions,
        state)``, as ``predict``."""
        return _call(self, observation, state, episode_start)

    def run_episodes(
        self,
        config: _core.TaskConfig,
        cases: np.ndarray,
        action_mode: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
        seeds: Sequence[int] | None = None,
    ):
        """Whole episodes in Rust, as ``FLCTPolicy.run_episodes`` (the same tuple): every step
        this planner acts on the running envs' observations exactly as ``predict`` does when
        the per-step vector runner calls it, and the plans it follows carry over likewise."""
        if action_mode != self.action_mode:
            raise ValueError(
                f"this planner plans in action_mode {self.action_mode!r}, not {action_mode!r}"
            )
        cases = np.ascontiguousarray(np.asarray(cases, dtype=np.float64).reshape(-1, 4))
        return self._core.run_episodes(
            config,
            cases,
            action_mode,
            flc_c_fll,
            record_paths,
            seeds=None if seeds is None else [int(s) for s in seeds],
        )

    def plan(self, state, max_steps: int | None = None):
        """A plan from the exact start ``(x, y, alpha, beta)`` (degrees):
        ``(actions, outcome, value, rollouts)``."""
        return self._core.plan(tuple(float(v) for v in state), max_steps)

    def coach(self, observation, near, min_margin: float = 0.0):
        """Coached labels (He, Daume and Eisner, 2012) for a learner acting ``near`` at
        ``observation`` ((n, 4); ``near`` (n,) or (n, 1)): per row, the first action of the
        guidance law whose rollout from there docks (with a margin of at least ``min_margin``
        in [0, 1], as in a plan's value ``1 + margin``) and whose first action is nearest the
        learner's; a row where none does gets the first action of a full plan. Returns
        ``(actions (n, 1) float32, coached (n,) bool)``; the plans ``predict`` follows are
        untouched."""
        obs = np.ascontiguousarray(np.asarray(observation, dtype=np.float32))
        if obs.ndim != 2 or obs.shape[1] != 4:
            raise ValueError(f"observation must have shape (n, 4), got {obs.shape}")
        near = np.ascontiguousarray(np.asarray(near, dtype=np.float32).reshape(-1, 1))
        if len(near) != len(obs):
            raise ValueError(f"near must have {len(obs)} rows, got {len(near)}")
        m = min_margin
        if isinstance(m, bool) or not isinstance(m, int | float) or not 0.0 <= m <= 1.0:
            raise ValueError(f"invalid min_margin = {m!r}: allowed a number in [0, 1]")
        return self._core.coach(obs, near, float(m))

    def reset(self) -> None:
        """Forgets the plans being followed."""
        self._core.reset()

    @property
    def searches(self) -> int:
        """Full searches run by ``predict`` so far."""
        return self._core.searches

    def __reduce__(self):
        args = dict(self._args)
        return (_planner_from_kwargs, (args,))


def _planner_from_kwargs(kwargs):
    return PlannerPolicy(**kwargs)
