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

from truck_env.benchmark.resolve import Policy
from truck_env.benchmark.runner import policy_actions
from truck_env.benchmark.stats import OUTCOMES
from truck_env.env import TruckTrailerEnv
from truck_env.fileio import atomic_write, check_output_path

OUTCOME_COLOURS = {
    "docked": "#2ca02c",
    "missed": "#ff7f0e",
    "jackknifed": "#d62728",
    "out_of_bounds": "#9467bd",
    "truncated": "#7f7f7f",
}


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s).strip("_")


def _pyplot(flag: str, extra: str):
    """matplotlib's pyplot on the Agg backend, or a one-line error naming ``flag``."""
    try:
        import matplotlib
    except ImportError:
        raise ValueError(f"{flag} needs matplotlib: pip install 'truck-env[{extra}]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def check_output_dir(directory: str | Path, flag: str) -> None:
    """Refuses, before any episode runs, an output directory (``--plot``, ``--video``) that
    exists and is not a directory, or whose parent cannot take it (``ValueError`` naming
    ``flag``). A missing directory is made when the files are written."""
    d = Path(directory)
    if d.is_symlink() or (d.exists() and not d.is_dir()):
        raise ValueError(f"{flag}: {d} exists and is not a directory")
    if d.is_dir():
        check_output_path(d / ".truck-env-probe", flag)
    else:
        check_output_path(d, flag)


def check_extras(*, plot: bool = False, video: bool = False) -> None:
    """Refuses, before any episode runs, ``--plot`` without matplotlib and ``--video`` without
    moviepy (one-line ``ValueError``s)."""
    if plot:
        _pyplot("--plot", "plot")
    if video:
        try:
            import moviepy  # noqa: F401
        except ImportError:
            raise ValueError("--video needs moviepy: pip install 'truck-env[video]'") from None


def _save(fig, path: Path) -> None:
    """``fig`` as a PNG written whole (``fileio.atomic_write``), never through a symlink or
    over a device."""
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png", dpi=120)


def outcome_map_figure(report: dict[str, Any], r: dict[str, Any]):
    """The outcome map of one result ``r`` of ``report`` as a matplotlib figure: for ``grid``
    initial x by initial alpha, a panel per initial y, a cell per case coloured by outcome;
    for other suites a dot per case (initial x by initial alpha)."""
    plt = _pyplot("--plot", "plot")
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    suite = report["suite"]
    cases = np.array(suite["cases"], dtype=np.float64).reshape(-1, 4)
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
                aspect="auto", extent=(xs[0] - 10, xs[-1] + 10, als[0] - 15, als[-1] + 15),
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
    fig.suptitle(
        f"{r['name']} on {suite['name']} ({r['dynamics']}): success {m['success_rate']:.3f}"
    )
    legend = [Patch(color=OUTCOME_COLOURS[o], label=o) for o in OUTCOMES]
    fig.legend(handles=legend, loc="lower center", ncol=len(OUTCOMES), fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def _rig(ax, state, color, trailer_length=8.0, cab_length=2.0, alpha=0.9):
    """The trailer (from its rear at x, y) and the cab, as two thick segments."""
    x, y, a, b = state
    ar, hr = np.radians(a), np.radians(a + b)
    hx, hy = x + trailer_length * np.sin(ar), y + trailer_length * np.cos(ar)
    cx, cy = hx + cab_length * np.sin(hr), hy + cab_length * np.cos(hr)
    ax.plot([x, hx], [y, hy], color=color, lw=3, solid_capstyle="butt", alpha=alpha)
    ax.plot([hx, cx], [hy, cy], color="black", lw=3, solid_capstyle="butt", alpha=alpha * 0.7)


def trajectory_figure(
    start: Sequence[float],
    runs: Sequence[tuple[str, np.ndarray, dict[str, Any]]],
    *,
    tol_x: float = 3.0,
    title: str | None = None,
    size: float = 5.0,
    legend: bool = True,
    zoom: bool = False,
    colours: Sequence[str] | None = None,
):
    """One start state's trailer-rear paths as a matplotlib figure: ``runs`` are ``(label,
    path (k, 2), episode record)``; the rig is drawn at the start (grey) and at each run's end
    (the run's colour), the dock as the band ``|x| <= tol_x`` under the dock line. The axes
    show the paper's workspace (x in [-105, 105], y from the dock up) or, with ``zoom``, the
    paths' bounding box; the workspace's edges (|x| = 100, y = 300) are dashed."""
    plt = _pyplot("--html", "html")
    from matplotlib.ticker import MaxNLocator

    colours = list(colours or ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"])
    fig, ax = plt.subplots(figsize=(size, size))
    pts = [np.asarray(start[:2], dtype=np.float64)[None, :]]
    for k, (label, path, e) in enumerate(runs):
        c = colours[k % len(colours)]
        fx, _, fa, _ = e["final"]
        ax.plot(path[:, 0], path[:, 1], color=c, lw=1.6,
                label=f"{label}: {e['outcome']}, x={fx:.2f}, alpha={fa:.1f}")  # fmt: skip
        _rig(ax, e["final"], c)
        pts.append(np.asarray(path, dtype=np.float64).reshape(-1, 2))
    _rig(ax, start, "0.45")
    ax.plot([start[0]], [start[1]], "ko", ms=3)
    ax.axhline(0, color="black", lw=1)
    ax.fill_between([-tol_x, tol_x], -5, 0, color="tab:green", alpha=0.45, lw=0)
    for x in (-100, 100):
        ax.axvline(x, color="0.5", lw=0.8, ls="--")
    ax.axhline(300, color="0.5", lw=0.8, ls="--")
    allp = np.concatenate(pts)
    if zoom:
        (x0, y0), (x1, y1) = allp.min(axis=0) - 12, allp.max(axis=0) + 12
        cx, cy, half = (x0 + x1) / 2, (y0 + y1) / 2, max(x1 - x0, y1 - y0, 40) / 2
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
    else:
        ax.set_xlim(-105, 105)
        ax.set_ylim(-8, max(200.0, float(allp[:, 1].max()) + 15))
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.tick_params(labelsize=8)
    ax.xaxis.set_major_locator(MaxNLocator(6))
    ax.yaxis.set_major_locator(MaxNLocator(8))
    if title:
        ax.set_title(title, fontsize=9)
    if legend:
        ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    return fig


def plot_report(report: dict[str, Any], directory: str | Path) -> list[Path]:
    """Writes pictures of ``report`` to ``directory``; returns the files written.

    Trajectories (needs the report from ``evaluate(..., record_paths=True)``) for suites of at
    most 12 cases (the ``paper`` suite): one figure per dynamics, a panel per case, every
    policy's trailer-rear path on it. ``grid``: a success map per policy and dynamics (initial
    x by initial alpha, a panel per initial y, coloured by outcome). Other suites of more than
    12 cases: initial x by initial alpha, a dot per case coloured by outcome.
    """
    plt = _pyplot("--plot", "plot")
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    written = []
    suite = report["suite"]
    cases = np.array(suite["cases"], dtype=np.float64).reshape(-1, 4)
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
            _save(fig, f)
            plt.close(fig)
            written.append(f)
        for r in rows if not small or suite["name"] == "grid" else []:
            fig = outcome_map_figure(report, r)
            f = d / f"outcomes_{_slug(suite['name'])}_{_slug(r['name'])}_{dyn}.png"
            _save(fig, f)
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
                    action = policy_actions(p, obs[None, :])[0]
                    obs, _, term, trunc, _ = env.step(action)
                    if term or trunc:
                        break
                env.close()
                written += sorted(out.glob(f"{prefix}-episode-*.mp4"))
    return written
