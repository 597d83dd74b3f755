"""The HTML report of a benchmark (``truck-env eval --html PATH``): one self-contained file
(inline CSS, figures as base64 PNGs, no script, nothing fetched) for a CI artifact.

It shows the summary table (success with its Wilson 95% interval, outcomes, final errors), the
paired comparisons (McNemar exact), the outcome map of each result (suites of more than 12
cases; for ``grid`` the success map), the trajectories of every case for suites of at most 12
cases (for ``paper`` the paper's Figs 9 to 11, every policy on one axes) and a gallery of
failed episodes (not docked), at most ``GALLERY_CAP``, taken in turn from each result so every
policy shows its failures, lowest case numbers first; the report says how many were left out.

Trajectories come from the report's ``_paths`` (``evaluate(..., record_paths=True)``) or, when
it has none, from re-running only the cases drawn (the gallery's and those of a small suite)
with the same policies and settings. Episodes are deterministic, so a re-run gives the same
episode; a card says so if it did not.

The template is ``templates/report.html.j2`` (Jinja2, autoescaped). Jinja2 and matplotlib
(the ``html`` extra) are imported when a report is rendered, not when this module is.
"""

from __future__ import annotations

import base64
import io
import os
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.benchmark.resolve import Policy
from truck_env.benchmark.runner import run_episodes
from truck_env.benchmark.stats import OUTCOMES
from truck_env.fileio import atomic_write, check_output_path
from truck_env.reporting.plots import OUTCOME_COLOURS, outcome_map_figure, trajectory_figure
from truck_env.reporting.report import TABLE_HEAD, machine, report_header, table_rows

#: At most this many failed episodes get a card in the gallery.
GALLERY_CAP = 24
#: Suites of at most this many cases get a trajectory figure per case.
SMALL_SUITE = 12
PAPER_FIGS = ("Fig. 9", "Fig. 10", "Fig. 11")
_NEEDS = "--html needs jinja2 and matplotlib: pip install 'truck-env[html]'"


def check_html_path(path: str | os.PathLike, flag: str = "--html") -> Path:
    """Refuses, before any episode runs, a path that cannot be written (a missing directory,
    a directory) and a missing Jinja2 or matplotlib, with a one-line ``ValueError``."""
    p = Path(path)
    if p.is_dir() and not p.is_symlink():
        raise ValueError(f"{flag} {path} is a directory, expected a file path")
    if not p.absolute().parent.is_dir():
        raise ValueError(f"{flag} directory does not exist: {p.absolute().parent}")
    # A target that is not a regular file, or a directory that takes no new file.
    check_output_path(p, flag)
    try:
        import jinja2  # noqa: F401
        import matplotlib  # noqa: F401
    except ImportError:
        raise ValueError(_NEEDS) from None
    return p


def _png(fig, dpi: int) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _gallery_picks(report: dict[str, Any], cap: int) -> tuple[list[tuple[int, int]], int]:
    """(result index, case) of the failed episodes to show, in turn from each result; and
    how many failed in all."""
    failed = [
        [e["case"] for e in r["episodes"] if e["outcome"] != "docked"] for r in report["policies"]
    ]
    picks = []
    for k in range(max((len(f) for f in failed), default=0)):
        picks += [(i, f[k]) for i, f in enumerate(failed) if k < len(f)]
    return sorted(picks[:cap]), sum(len(f) for f in failed)


def _trajectories(report, policies, wanted: dict[int, list[int]]):
    """{(result index, case): (path, episode of the re-run or None)} for the wanted cases."""
    cfg = report["config"]
    cases = np.array(report["suite"]["cases"], dtype=np.float64).reshape(-1, 4)
    by_name = {p.name: p for p in policies or ()}
    out = {}
    for i, want in wanted.items():
        r = report["policies"][i]
        if "_paths" in r:
            out.update({(i, c): (r["_paths"][c], None) for c in want})
            continue
        if r["name"] not in by_name:
            continue
        recs, paths = run_episodes(
            by_name[r["name"]], cases[want], dynamics=r["dynamics"],
            tolerance=cfg["tolerance"], tol_x=cfg["tol_x"], tol_alpha=cfg["tol_alpha"],
            max_steps=cfg["max_steps"], record_paths=True, progress=False,
            backend=cfg.get("backend", "auto"),
        )  # fmt: skip
        out.update({(i, c): (p, e) for c, p, e in zip(want, paths, recs, strict=True)})
    return out


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return a["outcome"] == b["outcome"] and a["steps"] == b["steps"] and a["final"] == b["final"]


def _num(v: float) -> str:
    t = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if t == "-0" else t


def _state(s: Sequence[float]) -> str:
    return f"({_num(s[0])}, {_num(s[1])}, {_num(s[2])}°, {_num(s[3])}°)"


def render_html(
    report: dict[str, Any],
    policies: Sequence[Policy] | None = None,
    *,
    gallery_cap: int = GALLERY_CAP,
) -> str:
    """The report as one self-contained HTML page. ``policies`` (those that made ``report``)
    re-run the cases drawn when the report has no ``_paths``; without them those figures are
    left out, and the page says so."""
    try:
        import jinja2
    except ImportError:
        raise ValueError(_NEEDS) from None
    suite, cfg = report["suite"], report["config"]
    cases = np.array(suite["cases"], dtype=np.float64).reshape(-1, 4)
    rows = report["policies"]
    small = len(cases) <= SMALL_SUITE
    picks, n_failed = _gallery_picks(report, max(0, gallery_cap))
    wanted: dict[int, list[int]] = {}
    for i, c in picks:
        wanted.setdefault(i, []).append(c)
    if small:
        wanted = {i: list(range(len(cases))) for i in range(len(rows))}
    paths = _trajectories(report, policies, wanted)
    no_paths = sorted({rows[i]["name"] for i, w in wanted.items() if (i, w[0]) not in paths})

    summary = []
    for r, cells in zip(rows, table_rows(report), strict=True):
        m = r["metrics"]
        lo, hi = m["success_ci95"]
        summary.append({"cells": cells, "rate": m["success_rate"], "lo": lo, "hi": hi})

    maps = []
    if not small:
        for r in rows:
            fig = outcome_map_figure(report, r)
            maps.append({"title": f"{r['name']} ({r['dynamics']})", "src": _png(fig, 80)})

    figures = []
    if small:
        for dyn in cfg["dynamics"]:
            for j, start in enumerate(cases):
                ri = [i for i, r in enumerate(rows) if r["dynamics"] == dyn]
                runs = [(rows[i]["name"], paths[(i, j)][0], rows[i]["episodes"][j])
                        for i in ri if (i, j) in paths]  # fmt: skip
                if not runs:
                    continue
                name = PAPER_FIGS[j] if suite["name"] == "paper" else f"case {j}"
                title = f"{name}: start {_state(start)}, {dyn} dynamics"
                fig = trajectory_figure(start, runs, tol_x=cfg["tol_x"], size=5.4)
                figures.append({"title": title, "src": _png(fig, 90)})

    gallery = []
    for i, c in picks:
        r, e = rows[i], rows[i]["episodes"][c]
        path, rerun = paths.get((i, c), (None, None))
        src = None
        if path is not None:
            fig = trajectory_figure(e["start"], [(r["name"], path, e)], tol_x=cfg["tol_x"],
                                    size=3.6, legend=False, zoom=True,
                                    colours=[OUTCOME_COLOURS[e["outcome"]]])  # fmt: skip
            src = _png(fig, 80)
        fx, _, fa, _ = e["final"]
        gallery.append({
            "policy": r["name"], "dynamics": r["dynamics"], "case": c, "src": src,
            "start": _state(e["start"]), "outcome": e["outcome"], "steps": e["steps"],
            "final": _state(e["final"]), "abs_x": abs(fx), "abs_alpha": abs(fa),
            "x_over": abs(fx) > cfg["tol_x"], "alpha_over": abs(fa) > cfg["tol_alpha"],
            "docking_error": e["docking_error"],
            "rerun_outcome": None if rerun is None or _same(rerun, e) else rerun["outcome"],
        })  # fmt: skip

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("truck_env.reporting", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return env.get_template("report.html.j2").render(
        report=report,
        header=report_header(report),
        head=TABLE_HEAD,
        summary=summary,
        comparisons=report["comparisons"],
        maps=maps,
        figures=figures,
        paper=suite["name"] == "paper",
        no_paths=no_paths,
        gallery=gallery,
        gallery_cap=gallery_cap,
        n_failed=n_failed,
        colours={o: OUTCOME_COLOURS[o] for o in OUTCOMES},
        machine=machine(),
        generated=datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    )


def write_html(
    report: dict[str, Any],
    path: str | os.PathLike,
    policies: Sequence[Policy] | None = None,
    *,
    gallery_cap: int = GALLERY_CAP,
) -> Path:
    """Renders the report and writes it to ``path`` atomically (a temporary file in the same
    directory, then ``os.replace``): a failure leaves no half-written file."""
    out = check_html_path(path)
    text = render_html(report, policies, gallery_cap=gallery_cap)
    with atomic_write(out) as f:
        f.write(text)
    return out
