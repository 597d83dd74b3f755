"""The three cases of the paper's Figs 9 to 11, FLC_T alone and the cascade.

For each case it runs FLC_T in ``hitch`` mode (the paper's "solely running FLC_T": beta is set
to FLC_T's beta' each step, the trailer treated as a car) and FLC_T in ``setpoint`` mode with
the inner FLC_C (the paper's whole system), prints the outcome and final errors of each, and
saves one PNG per case with both trajectories on the same axes, as the paper's figures do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from truck_env.benchmark import suites
from truck_env.env import TruckTrailerEnv
from truck_env.policies import FLCTPolicy

#: The paper's Figs 9 to 11 by figure: (x, y, alpha, beta), v = 1, L_C = 2, L_T = 8 (the
#: ``paper`` suite's cases).
PAPER_CASES = dict(zip(("fig9", "fig10", "fig11"), suites.PAPER_CASES, strict=True))
RUNS = {"FLC_T alone (hitch)": "hitch", "cascade FLC_T + FLC_C (setpoint)": "setpoint"}


@dataclass
class Run:
    label: str
    mode: str
    outcome: str = "running"
    steps: int = 0
    states: list[tuple[float, float, float, float]] = field(default_factory=list)

    @property
    def final(self) -> tuple[float, float, float, float]:
        return self.states[-1]


def run_case(
    state, mode: str, policy=None, dynamics: str = "paper", label: str = "", **env_kwargs
) -> Run:
    """One episode from ``state`` under ``policy`` (FLC_T by default) in ``mode``."""
    policy = policy or FLCTPolicy()
    env = TruckTrailerEnv(action_mode=mode, dynamics=dynamics, **env_kwargs)
    obs, info = env.reset(options={"state": state})
    run = Run(label=label or mode, mode=mode)
    run.states.append((info["x"], info["y"], info["alpha"], info["beta"]))
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        run.states.append((info["x"], info["y"], info["alpha"], info["beta"]))
        if terminated or truncated:
            run.outcome, run.steps = info["outcome"], info["steps"]
            return run


def run_paper(dynamics: str = "paper", flc_t=None, flc_c=None) -> dict[str, list[Run]]:
    policy = FLCTPolicy(flc_t, flc_c)
    inner = {} if flc_c is None else {"flc_c": flc_c}
    return {
        name: [
            run_case(
                state,
                mode,
                policy,
                dynamics,
                label,
                **(inner if mode == "setpoint" else {}),
            )
            for label, mode in RUNS.items()
        ]
        for name, state in PAPER_CASES.items()
    }


def _rig(ax, s, trailer_length, cab_length, color):
    x, y, a, b = s
    ar, hr = math.radians(a), math.radians(a + b)
    hx, hy = x + trailer_length * math.sin(ar), y + trailer_length * math.cos(ar)
    cx, cy = hx + cab_length * math.sin(hr), hy + cab_length * math.cos(hr)
    ax.plot([x, hx], [y, hy], color=color, lw=2.2, solid_capstyle="butt", alpha=0.8)
    ax.plot([hx, cx], [hy, cy], color="black", lw=2.2, solid_capstyle="butt", alpha=0.6)


def plot_case(path: Path, name: str, runs: list[Run], every: int = 15) -> Path:
    """Saves one PNG: both trailer-rear paths, the rig drawn every ``every`` steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    x0, y0, a0, b0 = runs[0].states[0]
    fig, ax = plt.subplots(figsize=(6, 6))
    for run, c in zip(runs, colors, strict=False):
        xy = np.array([(s[0], s[1]) for s in run.states])
        fx, _, fa, _ = run.final
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            color=c,
            lw=1.5,
            label=f"{run.label}: {run.outcome}, x={fx:.2f}, alpha={fa:.1f}",
        )
        for s in run.states[::every]:
            _rig(ax, s, 8.0, 2.0, c)
    ax.axhline(0, color="black", lw=1)
    ax.fill_between([-3, 3], -4, 0, color="tab:green", alpha=0.4, label="dock (|x| <= 3)")
    ax.set_xlim(-100, 100)
    ax.set_ylim(-5, max(200.0, y0 + 20))
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(
        f"{name}: v = 1, L_C = 2, L_T = 8, (x, y) = ({x0:g}, {y0:g}), "
        f"alpha = {a0:g}, beta = {b0:g}",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = path / f"{name}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
