"""Tests of the CI gates (`truck_env.gating.gate`, `truck-env eval --baseline/--junit/
--write-baseline`, GITHUB_STEP_SUMMARY) and of the CI recipes (`action.yml`, docs/ci.md)."""

from __future__ import annotations

import copy
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from junitparser import Failure, JUnitXml

from truck_env import cli
from truck_env.benchmark.runner import SCHEMA
from truck_env.benchmark.stats import summarize
from truck_env.fuzzy import FuzzyController
from truck_env.gating import gate as g

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

# --------------------------------------------------------------------------- hand-built reports


def entry(name, outcomes, cases, dynamics="paper"):
    eps = [
        {"case": i, "start": list(c), "outcome": o, "steps": 100, "final": [0.0, 0.0, 0.0, 0.0],
         "path_length": 1.0, "path_ratio": 1.0, "docking_error": 0.0}
        for i, (c, o) in enumerate(zip(cases, outcomes, strict=True))
    ]  # fmt: skip
    return {"name": name, "kind": "fuzzy", "mode": "setpoint", "dynamics": dynamics,
            "source": {}, "metrics": summarize(eps), "episodes": eps}  # fmt: skip


def report(entries, cases, dynamics=("paper",), **config):
    cfg = {"dynamics": list(dynamics), "tolerance": "standard", "tol_x": 3.0, "tol_alpha": 10.0,
           "max_steps": 1000, "backend": "vector", "truck_env_version": "0"}  # fmt: skip
    cfg.update(config)
    return {
        "schema": SCHEMA,
        "suite": {
            "name": "random",
            "version": "random/1",
            "params": {},
            "n": len(cases),
            "cases": [list(c) for c in cases],
        },  # fmt: skip
        "config": cfg,
        "policies": entries,
        "comparisons": [],
    }


def cases(n):
    return [[float(i), 100.0, 0.0, 0.0] for i in range(n)]


def docked(n, misses=()):
    return ["missed" if i in misses else "docked" for i in range(n)]


def test_identical_reports_pass():
    c = cases(20)
    base = report([entry("a", docked(20, {3, 7}), c)], c)
    res = g.gate(base, copy.deepcopy(base), path="b.json")
    assert res.passed and res.regressions == []
    (row,) = res.rows
    assert (row.status, row.b, row.c, row.p, row.diff) == ("ok", 0, 0, 1.0, 0.0)
    assert row.baseline_rate == row.rate == 0.9


def test_significant_drop_is_a_regression_naming_everything():
    c = cases(40)
    base = report([entry("ctrl", docked(40), c)], c)
    now = report([entry("ctrl", docked(40, set(range(8))), c)], c)
    res = g.gate(base, now, alpha=0.05, path="b.json")
    (row,) = res.regressions
    assert (row.b, row.c) == (8, 0)
    assert row.p == pytest.approx(2 / 2**8)
    line = row.line()
    assert line.startswith("ctrl (paper) on suite random (random/1): success 1.000 -> 0.800")
    assert "p = 0.00781" in line and "significant drop (p < alpha 0.05)" in line
    assert "\n" not in line
    # The same drop is not significant at a stricter alpha, and no max-drop is set.
    assert g.gate(base, now, alpha=0.005).passed


def test_max_drop_gates_a_drop_that_is_not_significant_and_is_exact():
    c = cases(10)
    base = report([entry("a", docked(10), c)], c)
    now = report([entry("a", docked(10, {0}), c)], c)  # drop exactly 0.1, p = 1
    assert g.gate(base, now).passed
    assert g.gate(base, now, max_drop=0.1).passed  # not more than 0.1: 1/10 is not > 0.1
    res = g.gate(base, now, max_drop=0.09)
    (row,) = res.regressions
    assert row.reasons == ["drop 0.100 > max-drop 0.09"]
    assert g.gate(base, now, max_drop=0.0).regressions  # any drop at all


def test_improvements_are_reported_not_gated():
    c = cases(40)
    base = report([entry("a", docked(40, set(range(10))), c)], c)
    now = report([entry("a", docked(40), c)], c)
    res = g.gate(base, now, max_drop=0.0)
    assert res.passed
    assert res.rows[0].status == "improvement" and res.rows[0].c == 10
    assert "improvement" in g.format_gate(res)


def test_pairing_counts_discordant_cases_not_rates():
    # Same rate, different cases: b = c = 5, no drop, p = 1.
    c = cases(20)
    base = report([entry("a", docked(20, set(range(5))), c)], c)
    now = report([entry("a", docked(20, set(range(5, 10))), c)], c)
    (row,) = g.gate(base, now, max_drop=0.0).rows
    assert (row.b, row.c, row.p, row.status) == (5, 5, 1.0, "ok")


def test_entries_matched_by_name_and_dynamics_and_extra_baseline_entries_listed():
    c = cases(5)
    base = report(
        [entry("a", docked(5), c), entry("a", docked(5, {1}), c, "kinematic"),
         entry("old", docked(5), c)],
        c, dynamics=("paper", "kinematic"),
    )  # fmt: skip
    now = report(
        [entry("a", docked(5, {1}), c, "kinematic"), entry("a", docked(5), c)],
        c, dynamics=("kinematic", "paper"),
    )  # fmt: skip
    res = g.gate(base, now, max_drop=0.0)
    assert [(r.policy, r.dynamics, r.status) for r in res.rows] == [
        ("a", "kinematic", "ok"), ("a", "paper", "ok"),
    ]  # fmt: skip
    assert res.not_run == ["old (paper)"]
    assert "not in this run (not gated): old (paper)" in g.format_gate(res)


MISMATCHES = [
    ("schema", lambda r: r.update(schema="truck-env/eval/0"), "schema 'truck-env/eval/0'"),
    ("suite name", lambda r: r["suite"].update(name="hard"), "suite name hard vs random"),
    ("suite version", lambda r: r["suite"].update(version="random/0"),
     "suite version random/0 vs random/1"),
    ("case count", lambda r: r["suite"].update(cases=cases(4), n=4), "cases: 4 vs 5"),
    ("case values", lambda r: r["suite"]["cases"][2].__setitem__(2, 30.0),
     "cases differ from case 2: [2.0, 100.0, 30.0, 0.0] vs [2.0, 100.0, 0.0, 0.0]"),
    ("tol_x", lambda r: r["config"].update(tol_x=0.5), "tol_x 0.5 vs 3"),
    ("tol_alpha", lambda r: r["config"].update(tol_alpha=2.0), "tol_alpha 2 vs 10"),
    ("dynamics", lambda r: r["config"].update(dynamics=["paper", "kinematic"]),
     "dynamics paper, kinematic vs paper"),
    ("max_steps", lambda r: r["config"].update(max_steps=500), "max_steps 500 vs 1000"),
    ("entry", lambda r: r["policies"][0].update(name="other"), "no entry for a (paper)"),
]  # fmt: skip


@pytest.mark.parametrize(("change", "what"), [pytest.param(f, w, id=i) for i, f, w in MISMATCHES])
def test_mismatched_baselines_are_refused_naming_the_mismatch(change, what):
    c = cases(5)
    now = report([entry("a", docked(5), c)], c)
    base = copy.deepcopy(now)
    change(base)
    with pytest.raises(g.BaselineMismatch) as e:
        g.gate(base, now, path="b.json")
    msg = str(e.value)
    assert msg.startswith("baseline b.json does not match this run") and "\n" not in msg
    assert what in msg, msg


def test_episodes_that_disagree_with_their_suite_are_a_mismatch():
    c = cases(5)
    now = report([entry("a", docked(5), c)], c)
    base = copy.deepcopy(now)
    base["policies"][0]["episodes"][3]["start"] = [9.0, 100.0, 0.0, 0.0]
    with pytest.raises(g.BaselineMismatch, match=r"episodes of a \(paper\) start from other"):
        g.gate(base, now, path="b.json")


def test_all_mismatches_in_one_line():
    c = cases(5)
    now = report([entry("a", docked(5), c)], c)
    base = copy.deepcopy(now)
    base["config"].update(max_steps=10, tol_x=1.0)
    with pytest.raises(g.BaselineMismatch, match="tol_x 1 vs 3; max_steps 10 vs 1000"):
        g.check_compatible(base, now, "b.json")


@pytest.mark.parametrize(
    ("alpha", "max_drop", "flag"),
    [(0.0, None, "--alpha"), (1.0, None, "--alpha"), (-0.1, None, "--alpha"),
     (float("nan"), None, "--alpha"), (0.05, -0.01, "--max-drop"), (0.05, 1.01, "--max-drop"),
     (0.05, float("nan"), "--max-drop")],
)  # fmt: skip
def test_thresholds(alpha, max_drop, flag):
    with pytest.raises(ValueError, match=f"invalid {flag}"):
        g.check_thresholds(alpha, max_drop)


def test_thresholds_accept_the_closed_range_of_max_drop():
    g.check_thresholds(0.5, 0.0)
    g.check_thresholds(1e-9, 1.0)


# --------------------------------------------------------------------------- baseline files

GOOD = report([entry("a", docked(3), cases(3))], cases(3))


@pytest.mark.parametrize(
    ("content", "what"),
    [
        (b"", "invalid JSON at line 1 column 1 (empty or truncated?)"),
        (json.dumps(GOOD).encode()[:200], "invalid JSON"),
        (b"\x89PNG\r\n\x1a\n\x00\xff", "not UTF-8 text"),
        (b"[1, 2]", "expected a JSON object"),
        (json.dumps(dict(GOOD, schema="other/1")).encode(), "schema 'other/1', expected"),
        (json.dumps({k: v for k, v in GOOD.items() if k != "schema"}).encode(), "schema None"),
        (json.dumps({k: v for k, v in GOOD.items() if k != "config"}).encode(), "no 'config'"),
        (json.dumps(dict(GOOD, policies=[dict(GOOD["policies"][0], episodes=[])])).encode(),
         "bad policies[0].episodes (expected 3 episode records)"),
        (json.dumps(dict(GOOD, suite=dict(GOOD["suite"], n=7))).encode(), "bad suite.cases"),
    ],
    ids=["empty", "truncated", "binary", "list", "wrong schema", "no schema", "no config",
         "episodes", "n"],
)  # fmt: skip
def test_bad_baseline_files_name_the_file(tmp_path, content, what):
    p = tmp_path / "b.json"
    p.write_bytes(content)
    with pytest.raises(g.BaselineError) as e:
        g.load_baseline(p)
    msg = str(e.value)
    assert str(p) in msg and what in msg and "\n" not in msg, msg


def test_baseline_file_missing_or_unreadable(tmp_path):
    with pytest.raises(FileNotFoundError, match="baseline file not found: .*none.json"):
        g.load_baseline(tmp_path / "none.json")
    with pytest.raises(g.BaselineError, match=f"cannot read baseline {tmp_path}: Is a directory"):
        g.load_baseline(tmp_path)
    p = tmp_path / "b.json"
    p.write_text(json.dumps(GOOD))
    assert g.load_baseline(p) == GOOD


def test_write_text_atomic_replaces_whole_or_not_at_all(tmp_path, monkeypatch):
    p = tmp_path / "out.xml"
    g.write_text_atomic(p, "old\n", "--junit")
    assert p.read_text() == "old\n"

    def fail(*_):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(ValueError, match="--junit: cannot write .*out.xml: No space left"):
        g.write_text_atomic(p, "new\n", "--junit")
    assert p.read_text() == "old\n"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["out.xml"]  # no temporary left
    with pytest.raises(ValueError, match="--junit: directory not found: .*nodir"):
        g.write_text_atomic(tmp_path / "nodir" / "x.xml", "x", "--junit")


def test_junit_xml_parses_with_the_failures():
    c = cases(40)
    base = report([entry("a", docked(40), c), entry("b", docked(40), c)], c)
    now = report([entry("a", docked(40, set(range(8))), c), entry("b", docked(40), c)], c)
    res = g.gate(base, now, path="b.json")
    failures = g.failure_reasons(now, res, 0.9)
    xml = g.junit_xml(now, failures, res)
    suites = list(JUnitXml.fromstring(xml))
    assert [s.name for s in suites] == ["random"]
    (suite,) = suites
    assert (suite.tests, suite.failures) == (2, 1)
    cases_ = {tc.name: tc for tc in suite}
    assert set(cases_) == {"a (paper)", "b (paper)"}
    assert cases_["b (paper)"].is_passed
    (f,) = cases_["a (paper)"].result
    assert isinstance(f, Failure)
    assert f.type == "min-success+baseline"
    assert "success rate 0.800 below --min-success 0.9" in f.message
    assert "regression: a (paper) on suite random (random/1): success 1.000 -> 0.800" in f.message
    assert "baseline 1.0000, diff -0.2000" in cases_["a (paper)"].system_out


# --------------------------------------------------------------------------- the CLI


def run_cli(capsys, *args):
    rc = cli.main(["eval", "--no-progress", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(capsys, *args) -> str:
    rc, out, err = run_cli(capsys, *args)
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("truck-env: error: ")
    return lines[0]


@pytest.fixture
def fll(tmp_path):
    """The default FLC_T in ``ctrl/flc_t.fll`` (the controller under test) and a function that
    weakens it in place: CE moved towards +x (peak at 6)."""
    d = tmp_path / "ctrl"
    d.mkdir()
    p = d / "flc_t.fll"
    text = FuzzyController.default("flc_t").to_fll()
    p.write_text(text)

    def weaken():
        old = "term: CE Triangle -8 0 8"
        assert old in text
        p.write_text(text.replace(old, "term: CE Triangle 0 6 14"))

    return p, weaken


def test_gate_passes_on_an_identical_rerun(capsys, tmp_path, fll):
    p, _ = fll
    b, j = tmp_path / "base.json", tmp_path / "r.json"
    args = ("--suite", "grid", "--compare", "fuzzy", "--policy", "fuzzy", "--fll-t", str(p))
    rc, _, err = run_cli(capsys, *args, "--write-baseline", str(b), "--json", str(j))
    assert rc == 0, err
    assert json.loads(b.read_text()) == json.loads(j.read_text())
    assert json.loads(b.read_text())["schema"] == SCHEMA
    rc, out, err = run_cli(capsys, *args, "--baseline", str(b), "--max-drop", "0")
    assert rc == 0 and err == ""
    assert f"regression gate against {b} (alpha 0.05, max drop 0)" in out
    rows = [line.split() for line in out.splitlines() if line.startswith("fuzzy")]
    gate_rows = [r for r in rows if r[-1] == "ok"]
    assert [r[0] for r in gate_rows] == ["fuzzy", "fuzzy[flc_t]"]
    assert all(r[2:8] == ["1.000", "1.000", "+0.000", "0", "0", "1"] for r in gate_rows)


def test_gate_fails_on_a_weakened_controller(capsys, tmp_path, fll, monkeypatch):
    p, weaken = fll
    b, junit, summary = tmp_path / "base.json", tmp_path / "j.xml", tmp_path / "summary.md"
    summary.write_text("earlier step\n")
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(summary))
    args = ("--suite", "grid", "--compare", "fuzzy", "--policy", "fuzzy", "--fll-t", str(p))
    rc, _, err = run_cli(capsys, *args, "--write-baseline", str(b))
    assert rc == 0, err
    weaken()
    rc, out, err = run_cli(capsys, *args, "--baseline", str(b), "--junit", str(junit))
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    # 8 of the 135 grid cases are lost and none gained: McNemar p = 2 / 2**8.
    assert lines[0] == (
        "truck-env: regression: fuzzy[flc_t] (paper) on suite grid (grid/1): success 1.000 -> "
        "0.941 (-0.059), McNemar exact p = 0.00781 (only the baseline docked 8, only this run "
        "0): significant drop (p < alpha 0.05)"
    )
    assert re.search(r"fuzzy\[flc_t\]\s+paper\s+1\.000\s+0\.941.*regression", out)
    # The shipped controller in the same run is unchanged and passes.
    assert re.search(r"^fuzzy\s+paper\s+1\.000\s+1\.000\s+\+0\.000.*ok$", out, re.M)
    (suite,) = JUnitXml.fromfile(str(junit))
    tcs = {tc.name: tc for tc in suite}
    assert tcs["fuzzy (paper)"].is_passed
    (f,) = tcs["fuzzy[flc_t] (paper)"].result
    assert f.type == "baseline" and f.message == lines[0].removeprefix("truck-env: ")
    text = summary.read_text()
    assert text.startswith("earlier step\n## truck-env eval: grid")  # appended
    row = "| fuzzy[flc_t] | paper | 1.000 | 0.941 | -0.059 | 8 | 0 | 0.00781 | regression |"
    assert row in text
    assert "**Gate failed:**" in text and lines[0].removeprefix("truck-env: ") in text
    # A looser alpha lets this drop through; a max-drop of 5 points catches it anyway.
    rc, _, err = run_cli(capsys, *args, "--baseline", str(b), "--alpha", "0.001")
    assert rc == 0, err
    rc, _, err = run_cli(
        capsys, *args, "--baseline", str(b), "--alpha", "0.001", "--max-drop", "0.05"
    )
    assert rc == 1 and err.count("\n") == 1 and "drop 0.059 > max-drop 0.05" in err


def test_min_success_and_baseline_fail_together_in_junit(capsys, tmp_path, fll):
    p, weaken = fll
    b, junit = tmp_path / "base.json", tmp_path / "j.xml"
    args = ("--suite", "grid", "--policy", "fuzzy", "--fll-t", str(p))
    assert run_cli(capsys, *args, "--write-baseline", str(b))[0] == 0
    weaken()
    rc, _, err = run_cli(
        capsys, *args, "--baseline", str(b), "--min-success", "0.99", "--junit", str(junit)
    )
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 2
    assert lines[0] == (
        "truck-env: success rate below --min-success 0.99: fuzzy[flc_t] (paper) 0.941"
    )
    assert lines[1].startswith("truck-env: regression: fuzzy[flc_t] (paper)")
    (suite,) = JUnitXml.fromfile(str(junit))
    (tc,) = suite
    (f,) = tc.result
    assert f.type == "min-success+baseline"
    assert f.message.startswith("success rate 0.941 below --min-success 0.99; regression: ")


def test_junit_with_min_success_only(capsys, tmp_path):
    junit = tmp_path / "j.xml"
    rc, _, _ = run_cli(capsys, "--suite", "paper", "--policy", "fuzzy", "--policy", "flc-t",
                       "--min-success", "1.0", "--junit", str(junit))  # fmt: skip
    (suite,) = JUnitXml.fromfile(str(junit))
    assert suite.name == "paper" and suite.tests == 2
    rates = {tc.name: tc.system_out.split()[2] for tc in suite}
    failed = {tc.name for tc in suite if not tc.is_passed}
    assert failed == {name for name, r in rates.items() if float(r) < 1.0}
    assert rc == (1 if failed else 0)
    for tc in suite:
        if not tc.is_passed:
            assert tc.result[0].type == "min-success"


MISMATCH_RUNS = [
    ("tolerance", ("--tolerance", "strict"), "tol_x 3 vs 0.5; tol_alpha 10 vs 2"),
    ("max steps", ("--max-steps", "900"), "max_steps 1000 vs 900"),
    ("seed", ("--seed", "1"), "cases differ from case 0"),
    ("episodes", ("--episodes", "40"), "cases: 30 vs 40"),
    ("dynamics", ("--dynamics", "both"), "dynamics paper vs paper, kinematic"),
    ("suite", ("--suite", "grid"), "suite name random vs grid; suite version random/1 vs grid/1"),
    ("entry", ("--policy", "flc-t"), "no entry for flc-t (paper)"),
]


@pytest.mark.parametrize(("extra", "what"), [pytest.param(a, w, id=i) for i, a, w in MISMATCH_RUNS])
def test_cli_refuses_a_mismatched_baseline_and_writes_nothing(capsys, tmp_path, extra, what):
    b = tmp_path / "base.json"
    base = ("--suite", "random", "--episodes", "30", "--seed", "0", "--policy", "fuzzy")
    assert run_cli(capsys, *base, "--write-baseline", str(b))[0] == 0
    outs = [tmp_path / n for n in ("j.xml", "r.json", "w.json", "r.md")]
    args = [*base, *extra, "--baseline", str(b), "--junit", str(outs[0]), "--json", str(outs[1]),
            "--write-baseline", str(outs[2]), "--markdown", str(outs[3])]  # fmt: skip
    msg = one_line_error(capsys, *args)
    assert f"baseline {b} does not match this run" in msg and what in msg, msg
    assert not any(p.exists() for p in outs)


def test_cli_bad_input(capsys, tmp_path, monkeypatch):
    good = tmp_path / "good.json"
    assert run_cli(capsys, "--suite", "paper", "--write-baseline", str(good))[0] == 0
    out = tmp_path / "r.json"
    rows = [
        ((), str(tmp_path / "none.json"), "baseline file not found:"),
        ((), str(tmp_path), "cannot read baseline"),
        ((), b"", "invalid JSON"),
        ((), good.read_bytes()[:-40], "invalid JSON"),
        ((), good.read_text().replace(SCHEMA, "truck-env/eval/9").encode(), "schema"),
        ((), b"\xff\xfe\x00garbage", "not UTF-8"),
    ]
    for i, (_, content, what) in enumerate(rows):
        if isinstance(content, bytes):
            path = tmp_path / f"bad{i}.json"
            path.write_bytes(content)
        else:
            path = Path(content)
        msg = one_line_error(capsys, "--suite", "paper", "--baseline", str(path), "--json",
                             str(out))  # fmt: skip
        assert what in msg and str(path) in msg, msg
        assert not out.exists()
    # Unreadable: root reads any file whatever its mode, so the denial is simulated.
    real = os.open

    def deny(path, *a, **k):
        if Path(path) == good:
            raise PermissionError(13, "Permission denied")
        return real(path, *a, **k)

    monkeypatch.setattr(os, "open", deny)
    msg = one_line_error(capsys, "--suite", "paper", "--baseline", str(good))
    assert msg == f"truck-env: error: cannot read baseline {good}: Permission denied"
    monkeypatch.undo()
    missing = tmp_path / "nodir"
    for flag in ("--junit", "--write-baseline", "--json", "--markdown"):
        msg = one_line_error(capsys, "--suite", "paper", flag, str(missing / "x"))
        assert msg == (
            f"truck-env: error: {flag}: directory not found: {missing} (for {missing / 'x'})"
        )
    assert not missing.exists()
    for flag, value in (("--alpha", "0"), ("--alpha", "1"), ("--alpha", "-0.5"),
                        ("--alpha", "1.5"), ("--alpha", "nan"), ("--max-drop", "-0.1"),
                        ("--max-drop", "1.5"), ("--max-drop", "nan")):  # fmt: skip
        msg = one_line_error(capsys, "--suite", "paper", "--baseline", str(good), flag, value)
        assert f"invalid {flag} {value}" in msg, msg
    for flag in ("--alpha", "--max-drop"):
        msg = one_line_error(capsys, "--suite", "paper", flag, "0.1")
        assert msg == f"truck-env: error: {flag} needs --baseline"


def test_step_summary_without_a_gate_and_in_a_missing_directory(capsys, tmp_path, monkeypatch):
    s = tmp_path / "summary.md"
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(s))
    rc, _, err = run_cli(capsys, "--suite", "paper")
    assert rc == 0, err
    assert s.read_text().startswith("## truck-env eval: paper") and "Gate" not in s.read_text()
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(tmp_path / "no" / "s.md"))
    msg = one_line_error(capsys, "--suite", "paper")
    assert "GITHUB_STEP_SUMMARY: directory not found" in msg


def test_exit_codes_of_the_real_process(tmp_path, fll):
    p, weaken = fll
    b = tmp_path / "base.json"
    # the interpreter's own truck_env (the dev venv's editable install, or the installed wheel
    # under scripts/test-wheel), never the source tree put first on the path
    env = dict(os.environ)
    env.pop("GITHUB_STEP_SUMMARY", None)
    base = [PY, "-m", "truck_env.cli", "eval", "--no-progress", "--suite", "grid", "--policy",
            "fuzzy", "--fll-t", str(p)]  # fmt: skip

    def run(*extra):
        return subprocess.run([*base, *extra], capture_output=True, text=True, env=env)

    r = run("--write-baseline", str(b))
    assert r.returncode == 0, r.stderr
    assert run("--baseline", str(b)).returncode == 0
    r = run("--baseline", str(b), "--max-steps", "999")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "max_steps 1000 vs 999" in r.stderr
    weaken()
    r = run("--baseline", str(b))
    assert r.returncode == 1 and r.stderr.startswith("truck-env: regression: fuzzy[flc_t]")


# --------------------------------------------------------------------------- CI recipes


def _parse_eval(argv: list[str]):
    assert argv[0] == "eval", argv
    return cli.build_parser().parse_args(argv)  # SystemExit(2) if argparse refuses


def _run_action_step(tmp_path, overrides: dict[str, str]) -> list[str]:
    """Runs the action's eval step in bash with its inputs' defaults (and ``overrides``)
    substituted, a stand-in ``truck-env`` on PATH recording its arguments."""
    action = yaml.safe_load((ROOT / "action.yml").read_text())
    inputs = {k: str(v.get("default", "")) for k, v in action["inputs"].items()}
    inputs.update(overrides)
    (step,) = [s for s in action["runs"]["steps"] if s.get("id") == "eval"]
    assert step["shell"] == "bash"

    def subst(text: str) -> str:
        def one(m):
            assert m.group(1) in inputs, m.group(0)
            return inputs[m.group(1)]

        return re.sub(r"\$\{\{\s*inputs\.([\w-]+)\s*\}\}", one, text)

    bindir = tmp_path / "bin"
    bindir.mkdir(exist_ok=True)
    fake = bindir / "truck-env"
    fake.write_text('#!/bin/sh\nprintf "%s\\0" "$@" > "$ARGS_OUT"\n')
    fake.chmod(0o755)
    record = tmp_path / "args"
    env = {k: subst(str(v)) for k, v in step.get("env", {}).items()}
    env.update(PATH=f"{bindir}:{os.environ['PATH']}", ARGS_OUT=str(record))
    r = subprocess.run(["bash", "-e", "-c", subst(step["run"])], env=env, capture_output=True,
                       text=True, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return record.read_text().split("\0")[:-1]


def test_action_yml_is_a_composite_action_with_the_eval_inputs():
    action = yaml.safe_load((ROOT / "action.yml").read_text())
    for key in ("name", "description", "inputs", "runs"):
        assert action.get(key), key
    assert action["runs"]["using"] == "composite"
    steps = action["runs"]["steps"]
    assert isinstance(steps, list) and steps
    want = {"policy", "model", "suite", "episodes", "seed", "dynamics", "tolerance",
            "min-success", "baseline", "alpha", "max-drop", "junit", "safe-load",
            "python-version", "wheel"}  # fmt: skip
    assert want <= set(action["inputs"])
    for name, spec in action["inputs"].items():
        assert spec.get("description"), name
    assert action["inputs"]["safe-load"]["default"] in ("true", True)
    uses = [s.get("uses", "") for s in steps]
    assert any(u.startswith("actions/setup-python@") for u in uses)
    assert any(u.startswith("actions/upload-artifact@") for u in uses)
    (install,) = [s for s in steps if "pip install" in s.get("run", "")]
    assert "truck-env" in install["run"] + json.dumps(install.get("env", {}))
    (upload,) = [s for s in steps if s.get("uses", "").startswith("actions/upload-artifact@")]
    assert "always()" in upload["if"] and "inputs.junit" in upload["with"]["path"]


def test_action_command_with_defaults_is_valid_eval_syntax(tmp_path):
    argv = _run_action_step(tmp_path, {})
    args = _parse_eval(argv)
    assert args.policy == ["fuzzy"] and args.model == [] and args.suite == "grid"
    assert args.junit and args.baseline is None and args.safe_load is False


def test_action_command_with_a_model_uses_safe_load_and_the_gates(tmp_path):
    argv = _run_action_step(
        tmp_path,
        {"model": "agents/a.zip agents/b.zip", "policy": "", "baseline": "ci/base.json",
         "max-drop": "0.02", "min-success": "0.9", "dynamics": "paper kinematic",
         "suite": "random", "episodes": "500", "seed": "3", "args": "--max-steps 800"},
    )  # fmt: skip
    args = _parse_eval(argv)
    assert args.model == ["agents/a.zip", "agents/b.zip"] and args.policy == []
    assert args.safe_load is True
    assert (args.baseline, args.alpha, args.max_drop, args.min_success) == (
        "ci/base.json", 0.05, 0.02, 0.9,
    )  # fmt: skip
    assert args.dynamics == ["paper", "kinematic"] and args.max_steps == 800
    assert (args.suite, args.episodes, args.seed) == ("random", 500, 3)
    argv = _run_action_step(tmp_path, {"model": "a.zip", "safe-load": "false"})
    assert _parse_eval(argv).safe_load is False


def test_action_with_an_onnx_model_installs_and_loads_no_pytorch(tmp_path):
    # The eval step: ONNX files are data, no --safe-load (nothing to unpickle).
    argv = _run_action_step(tmp_path, {"model": "agents/setpoint.onnx", "policy": "fuzzy"})
    args = _parse_eval(argv)
    assert args.model == ["agents/setpoint.onnx"] and args.safe_load is False
    argv = _run_action_step(tmp_path, {"model": "agents/a.onnx agents/b.zip"})
    assert _parse_eval(argv).safe_load is True
    # The install step: the sb3 extra (PyTorch) only for a model zip.
    action = yaml.safe_load((ROOT / "action.yml").read_text())
    (install,) = [s for s in action["runs"]["steps"] if "pip install" in s.get("run", "")]
    bindir = tmp_path / "pybin"
    bindir.mkdir()
    fake = bindir / "python"
    fake.write_text('#!/bin/sh\nprintf "%s\\0" "$@" > "$ARGS_OUT"\n')
    fake.chmod(0o755)

    def installed(model: str) -> list[str]:
        env = {"TE_WHEEL": "", "TE_MODEL": model, "PATH": f"{bindir}:{os.environ['PATH']}",
               "ARGS_OUT": str(tmp_path / "pip")}  # fmt: skip
        r = subprocess.run(["bash", "-e", "-c", install["run"]], env=env, capture_output=True,
                           text=True, cwd=tmp_path)  # fmt: skip
        assert r.returncode == 0, r.stderr
        return (tmp_path / "pip").read_text().split("\0")[:-1]

    assert installed("a.onnx b.onnx")[-1] == "truck-env"
    assert installed("a.onnx b.zip")[-1] == "truck-env[sb3]"
    assert installed("")[-1] == "truck-env"


def test_gitlab_snippet_in_docs_is_valid(tmp_path):
    text = (ROOT / "docs" / "ci.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", text, re.S)
    jobs = [yaml.safe_load(b) for b in blocks if "script:" in b]
    assert jobs
    commands = []
    for doc in jobs:
        for job in doc.values():
            if isinstance(job, dict) and "script" in job:
                commands += [c for c in job["script"] if c.startswith("truck-env eval")]
                assert job["artifacts"]["reports"]["junit"]
    assert commands
    for c in commands:
        args = _parse_eval(shlex.split(c)[1:])
        assert args.junit and args.baseline
