"""CI gates over a benchmark report: the regression gate against a stored report, the
``--min-success`` gate's per-entry reasons, the JUnit XML and the Markdown job summary, and the
file helpers they use (``truck-env eval --baseline/--junit/--write-baseline``; the bounded
reads and the writes that never replace what is not a regular file are ``truck_env.fileio``').

## Regression gate (``gate``)

Every entry of this run (one policy under one dynamics) is compared with the entry of the same
name and dynamics in a stored ``truck-env/eval/1`` report (the baseline), paired case by case
as the report's comparisons are (``stats.compare``: McNemar's exact test on the cases only one
of the two docked). An entry **regresses** when its success rate is lower and McNemar's
``p < alpha``, or when it dropped by more than ``max_drop`` (a fraction, compared exactly:
``(k_baseline - k_now) / n > max_drop``). A higher rate is an improvement: reported, never
gated.

The two reports must measure the same thing (``check_compatible``): the same schema, suite
name and version, the same cases in the same order, the same ``tol_x`` and ``tol_alpha``, the
same set of dynamics and the same step limit, and the baseline must hold every entry of this
run; otherwise a ``BaselineMismatch`` (a ``ValueError``) names every difference in one line.
Entries of the baseline that this run lacks are listed, not gated. A baseline holding two
entries for one (policy, dynamics) is refused when it is read (``validate_report``).

Everything here but the two file helpers (``load_baseline``, ``write_text_atomic``) is a pure
function of its arguments.
"""

from __future__ import annotations

import json
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from truck_env.benchmark.runner import SCHEMA
from truck_env.benchmark.stats import OUTCOMES, compare
from truck_env.fileio import (
    MAX_DEPTH,
    check_depth,
    check_output_path,  # noqa: F401 - re-exported for the CLI
    read_bounded,
    write_bytes_atomic,
)
from truck_env.reporting.report import format_markdown, md_escape, md_row


class BaselineError(ValueError):
    """A baseline file that cannot be read as a ``truck-env/eval/1`` report."""


class BaselineMismatch(ValueError):
    """A baseline that measured something other than this run."""


# --------------------------------------------------------------------------- files

#: A baseline larger than this is refused before it is read (a 2000-case report with four
#: entries is about 4 MB).
MAX_BASELINE_BYTES = 256 * 2**20


def write_text_atomic(path: str | os.PathLike, text: str, flag: str) -> None:
    """Writes ``text`` to ``path`` whole or not at all (``fileio.atomic_write``: an unnamed
    temporary file in the same directory, named only when complete); a target that is not a
    regular file is refused, never replaced. Errors are a ``ValueError`` naming ``flag`` and
    the path."""
    write_bytes_atomic(path, text, flag)


def _where(report: Any, key: str, kind: type | tuple, path: str) -> Any:
    if not isinstance(report, dict) or key not in report:
        raise BaselineError(f"baseline {path}: not a {SCHEMA} report: no {key!r}")
    v = report[key]
    if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
        raise BaselineError(f"baseline {path}: not a {SCHEMA} report: bad {key!r}")
    return v


def validate_report(report: Any, path: str) -> dict[str, Any]:
    """Checks that ``report`` has the parts of a ``truck-env/eval/1`` report the gate reads;
    returns it or raises ``BaselineError`` naming ``path`` and the first bad part."""
    if not isinstance(report, dict):
        raise BaselineError(f"baseline {path}: expected a JSON object (a {SCHEMA} report)")
    schema = report.get("schema")
    if schema != SCHEMA:
        raise BaselineError(f"baseline {path}: schema {schema!r}, expected {SCHEMA!r}")
    number = (int, float)

    def bad(what: str) -> BaselineError:
        return BaselineError(f"baseline {path}: not a {SCHEMA} report: bad {what}")

    suite = _where(report, "suite", dict, path)
    for k, kind in (("name", str), ("version", str), ("n", int), ("cases", list)):
        _where(suite, k, kind, path)
    cases = suite["cases"]
    if len(cases) != suite["n"] or not all(
        isinstance(c, list) and len(c) == 4 and all(isinstance(v, number) for v in c) for c in cases
    ):
        raise bad("suite.cases")
    config = _where(report, "config", dict, path)
    for k, kind in (("dynamics", list), ("tol_x", number), ("tol_alpha", number)):
        _where(config, k, kind, path)
    _where(config, "max_steps", int, path)
    if not all(isinstance(d, str) for d in config["dynamics"]):
        raise bad("config.dynamics")
    policies = _where(report, "policies", list, path)
    for i, r in enumerate(policies):
        if not isinstance(r, dict):
            raise bad(f"policies[{i}]")
        for k in ("name", "dynamics"):
            if not isinstance(r.get(k), str):
                raise bad(f"policies[{i}].{k}")
        eps = r.get("episodes")
        if not isinstance(eps, list) or len(eps) != suite["n"]:
            raise bad(f"policies[{i}].episodes (expected {suite['n']} episode records)")
        for j, e in enumerate(eps):
            if (
                not isinstance(e, dict)
                or e.get("outcome") not in OUTCOMES
                or not isinstance(e.get("start"), list)
            ):
                raise bad(f"policies[{i}].episodes[{j}]")
    seen: set[tuple[str, str]] = set()
    for i, r in enumerate(policies):
        key = (r["name"], r["dynamics"])
        if key in seen:
            raise BaselineError(
                f"baseline {path}: policies[{i}]: a second entry for {r['name']} "
                f"({r['dynamics']}); each (policy, dynamics) must appear once"
            )
        seen.add(key)
    return report


def load_baseline(path: str | os.PathLike) -> dict[str, Any]:
    """Reads and validates a stored report. A missing file is a ``FileNotFoundError``; an
    unreadable, non-text, truncated or wrong-schema one a ``BaselineError``; each names the
    file in one line."""
    p = Path(path)
    try:
        raw = read_bounded(p, "baseline", MAX_BASELINE_BYTES)
    except FileNotFoundError:
        raise FileNotFoundError(f"baseline file not found: {p}") from None
    except ValueError as e:
        raise BaselineError(str(e)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BaselineError(f"baseline {p}: not a JSON report (not UTF-8 text)") from None
    try:
        report = check_depth(json.loads(text), f"baseline {p}")
    except RecursionError:
        raise BaselineError(f"baseline {p}: nested deeper than {MAX_DEPTH} levels") from None
    except json.JSONDecodeError as e:
        raise BaselineError(
            f"baseline {p}: invalid JSON at line {e.lineno} column {e.colno} "
            f"(empty or truncated?): {e.msg}"
        ) from None
    except ValueError as e:
        raise BaselineError(str(e)) from None
    return validate_report(report, str(p))


# --------------------------------------------------------------------------- the gate


def _g(v: Any) -> str:
    return format(v, "g") if isinstance(v, float) else str(v)


def check_compatible(baseline: dict[str, Any], current: dict[str, Any], path: str) -> None:
    """Raises ``BaselineMismatch`` (one line naming every difference) unless ``baseline``
    measured what ``current`` measures (see the module docstring)."""
    diffs = []
    if baseline.get("schema") != current["schema"]:
        diffs.append(f"schema {baseline.get('schema')!r} vs {current['schema']!r}")
    bs, cs = baseline["suite"], current["suite"]
    for k in ("name", "version"):
        if bs[k] != cs[k]:
            diffs.append(f"suite {k} {bs[k]} vs {cs[k]}")
    if len(bs["cases"]) != len(cs["cases"]):
        diffs.append(f"cases: {len(bs['cases'])} vs {len(cs['cases'])}")
    else:
        for i, (a, b) in enumerate(zip(bs["cases"], cs["cases"], strict=True)):
            if [float(v) for v in a] != [float(v) for v in b]:
                diffs.append(f"cases differ from case {i}: {a} vs {b}")
                break
    bc, cc = baseline["config"], current["config"]
    for k in ("tol_x", "tol_alpha", "max_steps"):
        if float(bc[k]) != float(cc[k]):
            diffs.append(f"{k} {_g(bc[k])} vs {_g(cc[k])}")
    if set(bc["dynamics"]) != set(cc["dynamics"]):
        diffs.append(f"dynamics {', '.join(bc['dynamics'])} vs {', '.join(cc['dynamics'])}")
    have = {(r["name"], r["dynamics"]) for r in baseline["policies"]}
    missing = [
        f"{r['name']} ({r['dynamics']})"
        for r in current["policies"]
        if (r["name"], r["dynamics"]) not in have
    ]
    if missing:
        diffs.append(f"no entry for {', '.join(missing)}")
    if diffs:
        raise BaselineMismatch(
            f"baseline {path} does not match this run (baseline vs this run): " + "; ".join(diffs)
        )


@dataclass
class GateRow:
    """One entry's verdict: ``status`` is ``regression``, ``improvement`` (higher and
    ``p < alpha``) or ``ok``; ``reasons`` say why a regression is one."""

    policy: str
    dynamics: str
    suite: str
    n: int
    baseline_rate: float
    rate: float
    diff: float
    b: int
    c: int
    p: float
    status: str
    reasons: list[str] = field(default_factory=list)

    def line(self) -> str:
        """The one-line description of a regression (for stderr and the JUnit failure)."""
        return (
            f"{self.policy} ({self.dynamics}) on suite {self.suite}: success "
            f"{self.baseline_rate:.3f} -> {self.rate:.3f} ({self.diff:+.3f}), McNemar exact "
            f"p = {self.p:.3g} (only the baseline docked {self.b}, only this run {self.c}): "
            + " and ".join(self.reasons)
        )


@dataclass
class GateResult:
    """The regression gate's rows (this run's entries, in report order), the baseline's
    entries this run lacks, and the thresholds."""

    rows: list[GateRow]
    alpha: float
    max_drop: float | None
    baseline_path: str
    not_run: list[str] = field(default_factory=list)

    @property
    def regressions(self) -> list[GateRow]:
        return [r for r in self.rows if r.status == "regression"]

    @property
    def passed(self) -> bool:
        return not self.regressions


def check_thresholds(alpha: float, max_drop: float | None) -> None:
    """``alpha`` in (0, 1), ``max_drop`` in [0, 1] (or None), or a ``ValueError`` naming the
    flag."""
    if not (isinstance(alpha, int | float) and 0.0 < alpha < 1.0):
        raise ValueError(f"invalid --alpha {alpha}: allowed 0 < alpha < 1")
    if max_drop is not None and not (isinstance(max_drop, int | float) and 0 <= max_drop <= 1):
        raise ValueError(f"invalid --max-drop {max_drop}: allowed 0 <= D <= 1")


def gate(
    baseline: dict[str, Any],
    current: dict[str, Any],
    *,
    alpha: float = 0.05,
    max_drop: float | None = None,
    path: str = "baseline",
) -> GateResult:
    """The regression gate of ``current`` against ``baseline`` (see the module docstring);
    raises ``BaselineMismatch`` if they measured different things."""
    check_thresholds(alpha, max_drop)
    check_compatible(baseline, current, path)
    suite = f"{current['suite']['name']} ({current['suite']['version']})"
    base = {(r["name"], r["dynamics"]): r for r in baseline["policies"]}
    limit = None if max_drop is None else Fraction(repr(float(max_drop)))
    rows = []
    for r in current["policies"]:
        b = base[(r["name"], r["dynamics"])]
        try:
            c = compare(b, r)
        except ValueError:
            raise BaselineMismatch(
                f"baseline {path} does not match this run: the episodes of {r['name']} "
                f"({r['dynamics']}) start from other cases than its suite's"
            ) from None
        n = c["n"]
        kb = sum(e["outcome"] == "docked" for e in b["episodes"])
        kc = sum(e["outcome"] == "docked" for e in r["episodes"])
        p = c["mcnemar"]["p"]
        reasons = []
        if kc < kb and p < alpha:
            reasons.append(f"significant drop (p < alpha {alpha:g})")
        if limit is not None and n and Fraction(kb - kc, n) > limit:
            reasons.append(f"drop {(kb - kc) / n:.3f} > max-drop {max_drop:g}")
        if reasons:
            status = "regression"
        elif kc > kb and p < alpha:
            status = "improvement"
        else:
            status = "ok"
        rows.append(
            GateRow(
                policy=r["name"],
                dynamics=r["dynamics"],
                suite=suite,
                n=n,
                baseline_rate=kb / n if n else math.nan,
                rate=kc / n if n else math.nan,
                diff=c["success_diff"],
                b=c["mcnemar"]["b"],
                c=c["mcnemar"]["c"],
                p=p,
                status=status,
                reasons=reasons,
            )
        )
    ran = {(r["name"], r["dynamics"]) for r in current["policies"]}
    not_run = [f"{n} ({d})" for n, d in base if (n, d) not in ran]
    return GateResult(rows, alpha, max_drop, path, not_run)


_GATE_HEAD = ("policy", "dynamics", "baseline", "now", "diff", "only baseline", "only now",
              "McNemar p", "verdict")  # fmt: skip


def _gate_cells(g: GateResult) -> list[list[str]]:
    return [
        [r.policy, r.dynamics, f"{r.baseline_rate:.3f}", f"{r.rate:.3f}", f"{r.diff:+.3f}",
         str(r.b), str(r.c), f"{r.p:.3g}", r.status]
        for r in g.rows
    ]  # fmt: skip


def _gate_title(g: GateResult) -> str:
    drop = "" if g.max_drop is None else f", max drop {g.max_drop:g}"
    return f"regression gate against {g.baseline_path} (alpha {g.alpha:g}{drop})"


def format_gate(g: GateResult) -> str:
    """The gate's comparison table, for the terminal."""
    rows = [list(_GATE_HEAD)] + _gate_cells(g)
    widths = [max(len(r[i]) for r in rows) for i in range(len(_GATE_HEAD))]

    def fmt(r):
        return "  ".join(
            v.ljust(w) if i in (0, 1, 8) else v.rjust(w)
            for i, (v, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()

    out = [_gate_title(g), "", fmt(rows[0]), "  ".join("-" * w for w in widths)]
    out += [fmt(r) for r in rows[1:]]
    if g.not_run:
        out += ["", "in the baseline, not in this run (not gated): " + ", ".join(g.not_run)]
    return "\n".join(out)


def gate_markdown(g: GateResult) -> str:
    """The gate's comparison table as Markdown."""
    out = [f"### {md_escape(_gate_title(g))}", ""]
    out.append(md_row(_GATE_HEAD))
    out.append("|" + "|".join("---" if i in (0, 1, 8) else "---:" for i in range(9)) + "|")
    out += [md_row(r) for r in _gate_cells(g)]
    if g.not_run:
        out += [
            "",
            "In the baseline, not in this run (not gated): " + md_escape(", ".join(g.not_run)),
        ]
    return "\n".join(out) + "\n"


def min_success_reasons(report: dict[str, Any], threshold: float) -> dict[tuple[str, str], str]:
    """The ``--min-success`` gate: ``{(policy, dynamics): reason}`` for every entry whose
    success rate is below ``threshold``."""
    return {
        (r["name"], r["dynamics"]): (
            f"success rate {r['metrics']['success_rate']:.3f} below --min-success {threshold:g}"
        )
        for r in report["policies"]
        if r["metrics"]["success_rate"] < threshold
    }


def failure_reasons(
    report: dict[str, Any], gate_result: GateResult | None, min_success: float | None
) -> dict[tuple[str, str], list[tuple[str, str]]]:
    """Every failing entry's ``[(gate, reason), ...]``, gate ``min-success`` or ``baseline``."""
    out: dict[tuple[str, str], list[tuple[str, str]]] = {}
    if min_success is not None:
        for key, why in min_success_reasons(report, min_success).items():
            out.setdefault(key, []).append(("min-success", why))
    if gate_result is not None:
        for r in gate_result.regressions:
            why = "regression: " + r.line()
            out.setdefault((r.policy, r.dynamics), []).append(("baseline", why))
    return out


# Characters XML 1.0 cannot hold (C0 controls but tab, newline and carriage return; lone
# surrogates; U+FFFE, U+FFFF).
_XML_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def xml_text(text: Any) -> str:
    """``text`` with every character XML 1.0 cannot hold written as ``\\xNN`` (or
    ``\\uNNNN``), so the JUnit file parses whatever a policy is named."""

    def sub(m: re.Match) -> str:
        c = ord(m.group())
        return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"

    return _XML_BAD.sub(sub, str(text))


def junit_xml(
    report: dict[str, Any],
    failures: dict[tuple[str, str], list[tuple[str, str]]],
    gate_result: GateResult | None = None,
) -> str:
    """JUnit XML of a report: one ``testsuite`` per suite (a report has one), one
    ``testcase`` per policy x dynamics, with a ``failure`` carrying the failing gates'
    reasons (``type`` names the gates: ``min-success``, ``baseline``)."""
    suite = report["suite"]
    rows = {(r.policy, r.dynamics): r for r in gate_result.rows} if gate_result else {}
    n_fail = sum(1 for r in report["policies"] if (r["name"], r["dynamics"]) in failures)
    root = ET.Element(
        "testsuites", name="truck-env eval", tests=str(len(report["policies"])),
        failures=str(n_fail), errors="0",
    )  # fmt: skip
    ts = ET.SubElement(
        root, "testsuite", name=suite["name"], tests=str(len(report["policies"])),
        failures=str(n_fail), errors="0", skipped="0",
    )  # fmt: skip
    props = ET.SubElement(ts, "properties")
    cfg = report["config"]
    for k, v in (("suite_version", suite["version"]), ("cases", suite["n"]),
                 ("tol_x", cfg["tol_x"]), ("tol_alpha", cfg["tol_alpha"]),
                 ("max_steps", cfg["max_steps"]), ("schema", report["schema"])):  # fmt: skip
        ET.SubElement(props, "property", name=k, value=_g(v))
    for r in report["policies"]:
        key = (r["name"], r["dynamics"])
        m = r["metrics"]
        tc = ET.SubElement(
            ts, "testcase", name=f"{r['name']} ({r['dynamics']})",
            classname=f"truck-env.eval.{suite['name']}",
        )  # fmt: skip
        lo, hi = m["success_ci95"]
        out = [f"success rate {m['success_rate']:.4f} ({m['successes']}/{m['n']}), "
               f"95% CI [{lo:.4f}, {hi:.4f}]"]  # fmt: skip
        if key in rows:
            g = rows[key]
            out.append(
                f"baseline {g.baseline_rate:.4f}, diff {g.diff:+.4f}, McNemar exact p = "
                f"{g.p:.4g}: {g.status}"
            )
        if key in failures:
            gates = [g for g, _ in failures[key]]
            reasons = [why for _, why in failures[key]]
            f = ET.SubElement(tc, "failure", message="; ".join(reasons), type="+".join(gates))
            f.text = "\n".join(reasons)
        ET.SubElement(tc, "system-out").text = "\n".join(out)
    for el in root.iter():
        if el.text:
            el.text = xml_text(el.text)
        for k, v in el.attrib.items():
            el.attrib[k] = xml_text(v)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def summary_markdown(
    report: dict[str, Any], gate_result: GateResult | None, fail_lines: list[str]
) -> str:
    """The job summary: ``report.format_markdown``, the gate's table and the failing lines."""
    out = format_markdown(report)
    if gate_result is not None:
        out += "\n" + gate_markdown(gate_result)
    if fail_lines:
        out += "\n**Gate failed:**\n\n" + "".join(f"- {md_escape(line)}\n" for line in fail_lines)
    elif gate_result is not None:
        out += "\nGate passed.\n"
    return out
