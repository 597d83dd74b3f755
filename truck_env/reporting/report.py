"""Reports of a benchmark: the plain-text table, the Markdown summary, the JSON report's
public form (``schema: "truck-env/eval/1"``, described in ``truck_env.benchmark.runner``)
and the machine a figure came from.
"""

from __future__ import annotations

import os
import platform
import re
from typing import Any

import numpy as np

from truck_env import _core


def public_report(report: dict[str, Any]) -> dict[str, Any]:
    """The report without private entries (trajectories), ready for ``json.dump``."""
    out = dict(report)
    out["policies"] = [
        {k: v for k, v in r.items() if not k.startswith("_")} for r in report["policies"]
    ]
    return out


_MD_ESCAPES = {"\\": "\\\\", "|": "\\|", "&": "&amp;"}
# What GFM can read as raw HTML: "<" before a tag name, "/", "!" or "?" (an "<" before a
# space or "=", as in "|x| <= 3", is plain text and stays as it is).
_HTML_START = re.compile(r"<(?=[A-Za-z/!?])")
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def md_escape(text: Any) -> str:
    """``text`` safe inside a GitHub-flavoured Markdown table cell, heading or paragraph: one
    line (line breaks and other control characters become spaces), ``|`` and ``\\``
    backslash-escaped (GFM splits cells on any unescaped pipe, even in code), ``&`` as
    ``&amp;`` and an ``<`` that could open a tag as ``&lt;``, so no raw HTML passes through.
    Renders as the original text."""
    text = _CONTROL.sub(" ", str(text))
    text = "".join(_MD_ESCAPES.get(ch, ch) for ch in text)
    return _HTML_START.sub("&lt;", text)


def md_row(cells: Any) -> str:
    """One GFM table row of escaped cells."""
    return "| " + " | ".join(md_escape(c) for c in cells) + " |"


def _f(v: float | None, fmt: str = ".2f") -> str:
    return "-" if v is None else format(v, fmt)


def _pm(m: float | None, s: float | None) -> str:
    return "-" if m is None else f"{m:.2f}±{s:.2f}"


TABLE_HEAD = (
    "policy", "dynamics", "success", "95% CI", "docked", "missed", "jackknifed", "oob",
    "truncated", "|x| final", "|alpha| final", "steps", "path ratio", "dock err",
)  # fmt: skip


def table_rows(report: dict[str, Any]) -> list[list[str]]:
    rows = []
    for r in report["policies"]:
        m = r["metrics"]
        c = m["outcome_counts"]
        lo, hi = m["success_ci95"]
        rows.append([
            r["name"], r["dynamics"], _f(m["success_rate"], ".3f"), f"[{lo:.3f}, {hi:.3f}]",
            str(c["docked"]), str(c["missed"]), str(c["jackknifed"]), str(c["out_of_bounds"]),
            str(c["truncated"]), _pm(m["final_abs_x_mean"], m["final_abs_x_std"]),
            _pm(m["final_abs_alpha_mean"], m["final_abs_alpha_std"]),
            _f(m["steps_to_dock_mean"], ".1f"), _f(m["path_ratio_mean"], ".3f"),
            _f(m["docking_error_mean"]),
        ])  # fmt: skip
    return rows


def _comparison_lines(report: dict[str, Any]) -> list[str]:
    lines = []
    for c in report["comparisons"]:
        mc, zt = c["mcnemar"], c["z_test"]
        lines.append(
            f"{c['policy']} vs {c['baseline']} ({c['dynamics']}): success {c['success_diff']:+.3f}"
            f", McNemar exact p = {mc['p']:.3g} (only {c['baseline']}: {mc['b']}, only "
            f"{c['policy']}: {mc['c']}), z-test p = {zt['p']:.3g}: "
            + ("significant" if c["significant"] else "not significant")
            + " at 0.05"
        )
    return lines


def report_header(report: dict[str, Any]) -> str:
    s, cfg = report["suite"], report["config"]
    return (
        f"suite {s['name']} ({s['version']}, {s['n']} cases"
        + "".join(f", {k} {v}" for k, v in s["params"].items())
        + f"); docked if |x| <= {cfg['tol_x']:g} and |alpha| <= {cfg['tol_alpha']:g} deg "
        f"({cfg['tolerance']}); max {cfg['max_steps']} steps"
    )


def format_table(report: dict[str, Any]) -> str:
    """The report as a plain-text table for a terminal."""
    rows = [list(TABLE_HEAD)] + table_rows(report)
    widths = [max(len(r[i]) for r in rows) for i in range(len(TABLE_HEAD))]
    left = {0, 1}

    def fmt(r):
        return "  ".join(
            v.ljust(w) if i in left else v.rjust(w)
            for i, (v, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()

    out = [report_header(report), "", fmt(rows[0]), "  ".join("-" * w for w in widths)]
    out += [fmt(r) for r in rows[1:]]
    if report["suite"]["n"] <= 10:
        out += ["", "cases (x, y, alpha, beta): " + "; ".join(
            "(" + ", ".join(f"{v:g}" for v in c) + ")" for c in report["suite"]["cases"]
        )]  # fmt: skip
    comp = _comparison_lines(report)
    if comp:
        out += [""] + comp
    out += [
        "",
        "|x|, |alpha| final: mean±sd at the dock line (docked+missed); steps, path ratio: docked"
        " episodes; dock err: Kong-Kosko docking error, all episodes",
    ]
    return "\n".join(out)


def format_markdown(report: dict[str, Any]) -> str:
    """The report as GitHub-flavoured Markdown (for a CI job summary); every name and header
    escaped (``md_escape``) so the table renders with its columns whatever the names hold."""
    name = md_escape(report["suite"]["name"])
    out = [f"## truck-env eval: {name}", "", md_escape(report_header(report)), ""]
    out.append(md_row(TABLE_HEAD))
    out.append("|" + "|".join("---" if i < 2 else "---:" for i in range(len(TABLE_HEAD))) + "|")
    out += [md_row(r) for r in table_rows(report)]
    comp = _comparison_lines(report)
    if comp:
        out += ["", *[f"- {md_escape(c)}" for c in comp]]
    cases = report["suite"]["cases"]
    if len(cases) <= 200:
        # The one raw HTML of the page: GitHub's collapsible block, around numbers only.
        out += ["", f"<details><summary>{len(cases)} cases (x, y, alpha, beta)</summary>", ""]
        out += ["| # | x | y | alpha | beta |", "|---:|---:|---:|---:|---:|"]
        out += [f"| {i} | " + " | ".join(f"{v:.3f}" for v in c) + " |" for i, c in enumerate(cases)]
        out += ["", "</details>"]
    return "\n".join(out) + "\n"


def machine_info() -> dict[str, Any]:
    """The machine a figure came from: CPU model, cores this process may use, Python, numpy,
    platform and the core's batch kernel (``avx512``, ``avx2`` or ``baseline``)."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "cpu": model,
        "cores": cores,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "batch_kernel": _core.BATCH_KERNEL,
    }


def machine() -> str:
    """Cores and CPU model in one line, for reports and training summaries."""
    info = machine_info()
    return f"{info['cores']} cores, {info['cpu']}"
