"""Figures and videos of a benchmark: trajectory plots and success maps (the ``plot``
extra: matplotlib), MP4s through Gymnasium's ``RecordVideo`` (the ``video`` extra: moviepy).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.env import TruckTrailerEnv
from truck_env.evaluation.policy import Policy
from truck_env.evaluation.runner import _actions
from truck_env.evaluation.stats import OUTCOMES

OUTCOME_COLOURS = {
    "docked": "#2ca02c",
    "missed": "#ff7f0e",
    "jackknifed": "#d62728",
    "out_of_bounds": "#9467bd",
    "truncated": "#7f7f7f",
}


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s).strip("_")


def plot_report(report: dict[str, Any], directory: str | Path) -> list[Path]:
    """Writes pictures of ``report`` to ``directory``; returns the files written.

    Trajectories (needs the report from ``evaluate(..., record_paths=True)``) for suites of at
    most 12 cases (the ``paper`` suite): one figure per dynamics, a panel per case, every
    policy's trailer-rear path on it. ``grid``: a success map per policy and dynamics (initial
    x by initial alpha, a panel per initial y, coloured by outcome). Other suites of more than
    12 cases: initial x by initial alpha, a dot per case coloured by outcome.
    """
    try:
        import matplotlib
    except ImportError:
        raise ValueError("--plot needs matplotlib: pip install 'truck-env[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    written = []
    suite = report["suite"]
    cases = np.array(suite["cases"], dtype=np.float64).reshape(-1, 4)
    legend = [Patch(color=OUTCOME_COLOURS[o], label=o) for o in OUTCOMES]
    for dyn in report["config"]["dynamics"]:
        rows = [r for r in report["policies"] if r["dynamics"] == dyn]
        small = len(cases) <= 12
        if small and all("_paths" in r for r in rows):
            k = len(cases)
            fig, axes = plt.subplots(1, k, figsize=(4.2 * k, 5), squeeze=False)
            for j, ax in enumerate(axes[0]):
                for r in rows:
                    p = r["_paths"][j]
                    e = r["episodes"][j]
                    ax.plot(p[:, 0], p[:, 1], lw=1.5, label=f"{r['name']} ({e['outcome']})")
                x0, y0, a0, b0 = cases[j]
                ax.plot([x0], [y0], "ko", ms=4)
                ax.axhline(0, color="k", lw=0.8)
                ax.plot([0], [0], "k^", ms=8)
                ax.set_title(f"start ({x0:g}, {y0:g}, {a0:g}°, {b0:g}°)", fontsize=10)
                ax.set_xlim(-100, 100)
                ax.set_ylim(-10, max(220, y0 + 20))
                ax.set_aspect("equal")
                ax.set_xlabel("x")
                ax.legend(fontsize=7, loc="upper left")
            axes[0][0].set_ylabel("y")
            fig.suptitle(f"{suite['name']}: trailer rear paths ({dyn} dynamics)")
            fig.tight_layout()
            f = d / f"trajectories_{_slug(suite['name'])}_{dyn}.png"
            fig.savefig(f, dpi=120)
            plt.close(fig)
            written.append(f)
        for r in rows if not small or suite["name"] == "grid" else []:
            outcome = [e["outcome"] for e in r["episodes"]]
            code = np.array([OUTCOMES.index(o) for o in outcome])
            if suite["name"] == "grid":
                xs, ys, als = (np.unique(cases[:, i]) for i in range(3))
                fig, axes = plt.subplots(1, len(ys), figsize=(4.5 * len(ys), 3.6), squeeze=False)
                cmap = ListedColormap([OUTCOME_COLOURS[o] for o in OUTCOMES])
                for j, ax in enumerate(axes[0]):
                    img = np.full((len(als), len(xs)), np.nan)
                    for c, (x0, y0, a0, _) in zip(code, cases, strict=True):
                        if y0 == ys[j]:
                            img[np.searchsorted(als, a0), np.searchsorted(xs, x0)] = c
                    ax.imshow(
                        img, cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5, origin="lower",
                        aspect="auto",
                        extent=(xs[0] - 10, xs[-1] + 10, als[0] - 15, als[-1] + 15),
                    )  # fmt: skip
                    ax.set_xticks(xs)
                    ax.set_yticks(als)
                    ax.set_title(f"initial y = {ys[j]:g}")
                    ax.set_xlabel("initial x")
                axes[0][0].set_ylabel("initial alpha (deg)")
            else:
                fig, ax = plt.subplots(figsize=(6, 4.5))
                ax.scatter(cases[:, 0], cases[:, 2], c=[OUTCOME_COLOURS[o] for o in outcome], s=8)
                ax.set_xlabel("initial x")
                ax.set_ylabel("initial alpha (deg)")
            m = r["metrics"]
            fig.suptitle(f"{r['name']} on {suite['name']} ({dyn}): success {m['success_rate']:.3f}")
            fig.legend(handles=legend, loc="lower center", ncol=len(OUTCOMES), fontsize=8)
            fig.tight_layout(rect=(0, 0.08, 1, 1))
            f = d / f"outcomes_{_slug(suite['name'])}_{_slug(r['name'])}_{dyn}.png"
            fig.savefig(f, dpi=120)
            plt.close(fig)
            written.append(f)
    return written


def record_videos(
    policies: Sequence[Policy],
    cases: np.ndarray,
    directory: str | Path,
    *,
    dynamics: Sequence[str] = ("paper",),
    tolerance: str = "standard",
    tol_x: float | None = None,
    tol_alpha: float | None = None,
    max_steps: int = 1000,
) -> list[Path]:
    """Records one MP4 per (policy, dynamics, case) through Gymnasium's ``RecordVideo``
    (``<directory>/<policy>-<dynamics>-case<i>-episode-0.mp4``). Needs moviepy."""
    try:
        import moviepy  # noqa: F401
    except ImportError:
        raise ValueError("--video needs moviepy: pip install 'truck-env[video]'") from None
    from gymnasium.wrappers import RecordVideo

    out = Path(directory)
    written: list[Path] = []
    for d in dynamics:
        for p in policies:
            for i, case in enumerate(np.asarray(cases, dtype=np.float64).reshape(-1, 4)):
                prefix = f"{_slug(p.name)}-{d}-case{i}"
                env = TruckTrailerEnv(
                    action_mode=p.mode, dynamics=d, tolerance=tolerance, tol_x=tol_x,
                    tol_alpha=tol_alpha, max_episode_steps=max_steps, render_mode="rgb_array",
                    **p.env_kwargs,
                )  # fmt: skip
                with warnings.catch_warnings():
                    # One folder holds every case's video, by design.
                    warnings.filterwarnings("ignore", message=".*Overwriting existing videos")
                    env = RecordVideo(env, str(out), episode_trigger=lambda _: True,
                                      name_prefix=prefix, disable_logger=True)  # fmt: skip
                obs, _ = env.reset(options={"state": tuple(float(v) for v in case)})
                while True:
                    action = _actions(p, obs[None, :])[0]
                    obs, _, term, trunc, _ = env.step(action)
                    if term or trunc:
                        break
                env.close()
                written += sorted(out.glob(f"{prefix}-episode-*.mp4"))
    return written
