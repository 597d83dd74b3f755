"""The fuzzy baselines as policies with Stable-Baselines3's ``predict`` signature.

- ``CascadedFuzzyPolicy``: FLC_T then FLC_C, outputs theta: for ``action_mode="steer"``.
- ``FLCTPolicy``: FLC_T alone, outputs beta': for ``"setpoint"`` (the env's inner FLC_C closes
  the loop, i.e. the paper's whole system) and ``"hitch"`` (the paper's "FLC_T alone" run).

Both take single observations of shape (4,) or batches (n, 4) and return actions of shape
(1,) or (n, 1), so anything that evaluates an SB3 model (``evaluate_policy``, a loop over
``model.predict``) evaluates them too. Inference runs in Rust.
"""

from __future__ import annotations

import os

import numpy as np

from truck_env import _core
from truck_env.fuzzy import FuzzyController, as_controller

__all__ = ["CascadedFuzzyPolicy", "FLCTPolicy", "policy_for_mode"]

Source = FuzzyController | str | os.PathLike[str] | None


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

    def __call__(self, observation):
        return self.predict(observation)[0]

    def run_episodes(
        self,
        config: _core.TaskConfig,
        cases: np.ndarray,
        action_mode: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
    ):
        """Whole episodes of this policy in Rust, one from every case (``(n, 4)``, degrees):
        ``(outcome codes, steps, final states (n, 4), path lengths, paths or None)``, exactly
        what stepping a ``TruckTrailerVectorEnv`` with ``predict`` gives (see
        ``truck_env.evaluation.runner``). ``flc_c_fll``: the env's inner FLC_C (FLL text)."""
        cases = np.ascontiguousarray(np.asarray(cases, dtype=np.float64).reshape(-1, 4))
        return self._core.run_episodes(
            config, cases, action_mode, self._output, flc_c_fll, record_paths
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
