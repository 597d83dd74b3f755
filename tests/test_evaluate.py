"""Tests of `truck-env eval`: suites, metrics, statistics, reports and the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from truck_env import cli
from truck_env.benchmark import (
    OUTCOMES,
    SCHEMA,
    compare,
    evaluate,
    load_suite_file,
    make_suite,
    mcnemar_exact,
    resolve_policies,
    run_episodes,
    summarize,
    two_proportion_z,
    wilson_interval,
)
from truck_env.config import validate_state
from truck_env.reporting import format_markdown, format_table

# --------------------------------------------------------------------------- suites


def test_paper_suite_is_the_papers_three_cases():
    s = make_suite("paper")
    assert s.version == "paper/1"
    assert s.cases.tolist() == [[80, 180, 60, 30], [-40, 170, 20, 15], [-60, 120, 30, 0]]


def test_grid_has_135_cases_in_documented_order():
    s = make_suite("grid")
    assert len(s) == 135
    assert s.cases[0].tolist() == [-80, 100, -60, 0]
    assert s.cases[1].tolist() == [-80, 100, -30, 0]
    assert s.cases[5].tolist() == [-80, 150, -60, 0]
    assert s.cases[-1].tolist() == [80, 200, 60, 0]
    assert set(s.cases[:, 0]) == set(range(-80, 81, 20))
    assert set(s.cases[:, 1]) == {100, 150, 200}
    assert set(s.cases[:, 2]) == {-60, -30, 0, 30, 60}
    assert np.all(s.cases[:, 3] == 0)
    assert len({tuple(c) for c in s.cases}) == 135
    assert np.array_equal(make_suite("grid").cases, s.cases)


@pytest.mark.parametrize(
    "name, bounds",
    [
        ("random", [(-80, 80), (100, 200), (-60, 60), (-30, 30)]),
        ("hard", [(-100, 100), (40, 200), (-90, 90), (-45, 45)]),
    ],
)
def test_random_suites_deterministic_and_in_range(name, bounds):
    a = make_suite(name, episodes=500, seed=3)
    b = make_suite(name, episodes=500, seed=3)
    c = make_suite(name, episodes=500, seed=4)
    assert np.array_equal(a.cases, b.cases)
    assert not np.array_equal(a.cases, c.cases)
    assert a.cases.shape == (500, 4)
    assert a.version == f"{name}/1"
    assert a.params == {"episodes": 500, "seed": 3}
    for j, (lo, hi) in enumerate(bounds):
        assert lo <= a.cases[:, j].min() and a.cases[:, j].max() <= hi
        # Spread over the box, not bunched.
        assert a.cases[:, j].max() - a.cases[:, j].min() > 0.9 * (hi - lo)


def test_random_suite_documented_draw_order():
    rng = np.random.default_rng(7)
    want = np.column_stack(
        [rng.uniform(-80, 80, 5), rng.uniform(100, 200, 5), rng.uniform(-60, 60, 5)]
        + [rng.uniform(-30, 30, 5)]
    )
    assert np.array_equal(make_suite("random", episodes=5, seed=7).cases, want)


def test_unknown_suite_and_bad_episodes():
    with pytest.raises(ValueError, match="unknown suite"):
        make_suite("nope")
    with pytest.raises(ValueError, match="episodes"):
        make_suite("random", episodes=0)


def test_suite_file_csv_and_json(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("# my cases\nbeta,x,y,alpha\n0,10,100,5\n\n5,-20,150,-30\n")
    s = load_suite_file(csv)
    assert s.cases.tolist() == [[10, 100, 5, 0], [-20, 150, -30, 5]]
    assert s.name == "file:s.csv" and s.version.startswith("file/")
    js = tmp_path / "s.json"
    js.write_text('[[10, 100, 5, 0],\n {"x": -20, "y": 150, "alpha": -30, "beta": 5}]')
    assert np.array_equal(load_suite_file(js).cases, s.cases)
    assert load_suite_file(js).version == s.version  # same cases, same version


@pytest.mark.parametrize(
    "name, text, where, what",
    [
        ("a.csv", "x,y,alpha,beta\n1,100,0,0\n1,100,0\n", ":3:", "expected 4 fields"),
        ("b.csv", "x,y,alpha,beta\n1,100,0,0\n\n1,abc,0,0\n", ":4:", "y must be a number"),
        ("c.csv", "x,y,alpha\n1,100,0\n", ":1:", "header"),
        ("d.csv", "x,y,alpha,beta\n101,100,0,0\n", ":2:", "x = 101"),
        ("e.csv", "x,y,alpha,beta\n0,0,0,0\n", ":2:", "y = 0"),
        ("f.csv", "x,y,alpha,beta\n0,10,0,91\n", ":2:", "beta = 91"),
        ("g.json", "[[1, 100, 0, 0],\n [1, 100, 200, 0]]", ":2:", "alpha = 200"),
        ("h.json", '[[1, 100, 0, 0],\n\n {"x": 1, "y": 5}]', ":3:", "lacks alpha, beta"),
        ("i.json", "[[1, 100, 0, 0],\n [1, 100", ":2:", "invalid JSON"),
        ("j.json", '{"x": 1}', ":1:", "expected a JSON list"),
    ],
)
def test_suite_file_errors_name_file_and_line(tmp_path, name, text, where, what):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        load_suite_file(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}{where}"), msg
    assert what in msg
    assert "\n" not in msg


def test_suite_file_missing(tmp_path):
    with pytest.raises(FileNotFoundError, match="suite file not found"):
        load_suite_file(tmp_path / "none.csv")


def test_gc_paused_restores_the_collector_and_describe_lists_the_cases():
    import gc

    from truck_env.benchmark.suites import gc_paused

    assert gc.isenabled()
    with pytest.raises(RuntimeError), gc_paused():
        assert not gc.isenabled()
        raise RuntimeError("inside")
    assert gc.isenabled()  # restored on an error
    gc.disable()
    try:
        with gc_paused():
            pass
        assert not gc.isenabled()  # a collector the caller paused stays paused
    finally:
        gc.enable()
    suite = make_suite("random", episodes=7, seed=3)
    d = suite.describe()
    assert gc.isenabled()
    assert d["n"] == 7 and d["cases"] == suite.cases.tolist()


def test_validate_state_limits():
    assert validate_state((100, 300, -180, 90)) == (100, 300, -180, 90)
    for bad in [(0, 100, 0, float("nan")), (0, 301, 0, 0), (-100.5, 10, 0, 0), (0, 1, 0)]:
        with pytest.raises(ValueError):
            validate_state(bad)


# --------------------------------------------------------------------------- statistics


def test_wilson_known_values():
    lo, hi = wilson_interval(8, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.4902, 0.9433)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and round(hi, 4) == 0.2775
    lo, hi = wilson_interval(10, 10)
    assert round(lo, 4) == 0.7225 and hi == 1.0
    lo, hi = wilson_interval(50, 100)
    assert (round(lo, 4), round(hi, 4)) == (0.4038, 0.5962)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_mcnemar_exact_known_values():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(3, 3) == 1.0
    # b=0, c=5: 2 * 0.5**5
    assert mcnemar_exact(0, 5) == pytest.approx(0.0625)
    # b=1, c=9: 2 * (1 + 10) / 1024
    assert mcnemar_exact(9, 1) == pytest.approx(22 / 1024)
    # Large n: close to the continuity-corrected normal approximation (and no overflow).
    z = (300 - 1) / math.sqrt(8300)
    assert mcnemar_exact(4000, 4300) == pytest.approx(math.erfc(z / math.sqrt(2)), rel=0.02)


def test_two_proportion_z_known_value():
    z, p = two_proportion_z(50, 100, 65, 100)
    # pooled p = 0.575, se = sqrt(0.575 * 0.425 * 0.02)
    assert z == pytest.approx(0.15 / math.sqrt(0.575 * 0.425 * 0.02))
    assert p == pytest.approx(math.erfc(abs(z) / math.sqrt(2)))
    assert two_proportion_z(10, 10, 10, 10) == (0.0, 1.0)


# --------------------------------------------------------------------------- metrics


def ep(outcome, final, steps=100, start=(30.0, 40.0, 0.0, 0.0), path=60.0, case=0):
    x, y, a = final[0], final[1], final[2]
    return {
        "case": case,
        "start": list(start),
        "outcome": outcome,
        "steps": steps,
        "final": list(final),
        "path_length": path,
        "path_ratio": path / math.hypot(start[0], start[1]),
        "docking_error": math.sqrt(x * x + y * y + a * a),
    }


def test_summarize_on_hand_built_episodes():
    eps = [
        ep("docked", (1.0, 0.0, 2.0, 0.0), steps=100, path=55.0),
        ep("docked", (-3.0, 0.0, -4.0, 0.0), steps=200, path=65.0),
        ep("missed", (-5.0, 0.0, 12.0, 0.0), steps=150, path=70.0),
        ep("jackknifed", (20.0, 50.0, 30.0, 95.0), steps=40),
    ]
    m = summarize(eps)
    assert m["n"] == 4 and m["successes"] == 2
    assert m["success_rate"] == 0.5
    assert m["success_ci95"] == list(wilson_interval(2, 4))
    assert m["outcome_counts"] == {
        "docked": 2, "missed": 1, "jackknifed": 1, "out_of_bounds": 0, "truncated": 0,
    }  # fmt: skip
    assert m["outcome_rates"]["missed"] == 0.25
    assert set(m["outcome_rates"]) == set(OUTCOMES)
    # |x| and |alpha| over the dock-line episodes (docked + missed)
    assert m["n_dock_line"] == 3
    assert m["final_abs_x_mean"] == pytest.approx(3.0)
    assert m["final_abs_x_std"] == pytest.approx(2.0)  # sample std of 1, 3, 5
    assert m["final_abs_alpha_mean"] == pytest.approx(6.0)
    assert m["final_abs_alpha_std"] == pytest.approx(np.std([2, 4, 12], ddof=1))
    assert m["steps_to_dock_mean"] == 150.0
    assert m["path_ratio_mean"] == pytest.approx((55 / 50 + 65 / 50) / 2)
    errs = [math.hypot(1, 2), 5.0, 13.0, math.sqrt(20**2 + 50**2 + 30**2)]
    assert m["docking_error_mean"] == pytest.approx(np.mean(errs))


def test_summarize_without_docked_episodes_gives_nulls():
    m = summarize([ep("out_of_bounds", (101.0, 50.0, 3.0, 0.0))])
    assert m["success_rate"] == 0.0
    assert m["steps_to_dock_mean"] is None and m["path_ratio_mean"] is None
    assert m["final_abs_x_mean"] is None and m["final_abs_x_std"] is None
    assert summarize([ep("docked", (1.0, 0.0, 1.0, 0.0))])["final_abs_x_std"] == 0.0
    with pytest.raises(ValueError, match="unknown outcomes"):
        summarize([ep("crashed", (0.0, 0.0, 0.0, 0.0))])


def test_compare_is_paired():
    base = [ep("docked", (0, 0, 0, 0), case=i, start=(i, 100, 0, 0)) for i in range(6)]
    other = [dict(e) for e in base]
    for i in range(5):
        other[i] = dict(other[i], outcome="missed")
    other[5] = dict(other[5], outcome="docked")
    c = compare(
        {"name": "a", "dynamics": "paper", "episodes": base},
        {"name": "b", "dynamics": "paper", "episodes": other},
    )
    assert c["mcnemar"]["b"] == 5 and c["mcnemar"]["c"] == 0
    assert c["mcnemar"]["p"] == pytest.approx(0.0625)
    assert c["success_diff"] == pytest.approx(-5 / 6)
    assert c["significant"] is False
    with pytest.raises(ValueError, match="same cases"):
        compare(
            {"name": "a", "dynamics": "paper", "episodes": base},
            {"name": "b", "dynamics": "paper", "episodes": other[:3]},
        )


# --------------------------------------------------------------------------- running


def test_episode_records_are_consistent():
    (p,) = resolve_policies(["fuzzy"])
    recs, paths = run_episodes(p, make_suite("paper").cases, record_paths=True, progress=False)
    for r, path in zip(recs, paths, strict=True):
        assert r["outcome"] in OUTCOMES
        assert path.shape == (r["steps"] + 1, 2)
        assert path[0].tolist() == r["start"][:2]
        assert path[-1].tolist() == r["final"][:2]
        seg = np.hypot(*np.diff(path, axis=0).T).sum()
        assert r["path_length"] == pytest.approx(seg)
        assert r["path_ratio"] == pytest.approx(seg / math.hypot(*r["start"][:2]))
        assert r["path_ratio"] >= 1.0
        if r["outcome"] in ("docked", "missed"):
            assert r["final"][1] == pytest.approx(0.0, abs=1e-9)


def test_vector_and_lockstep_backends_agree():
    suite = make_suite("random", episodes=40, seed=1)
    for name in ("fuzzy", "flc-t"):
        pols = resolve_policies([name])
        a = evaluate(pols, suite, backend="vector", progress=False)
        b = evaluate(pols, suite, backend="single", progress=False)
        assert a["policies"][0]["episodes"] == b["policies"][0]["episodes"]


def _fused_suites():
    return [
        ("grid", make_suite("grid")),
        ("random-500", make_suite("random", episodes=500)),
        ("hard-500", make_suite("hard", episodes=500)),
    ]


@pytest.mark.parametrize("tolerance", ["standard", "strict"])
@pytest.mark.parametrize("which", range(3), ids=["grid", "random-500", "hard-500"])
def test_fused_episodes_equal_the_per_step_path(which, tolerance, tmp_path):
    """Whole episodes in Rust (backend auto, the policies' Rust-side controllers) give the
    per-step vector runner's report, case for case and bit for bit: records (path_length
    included), trajectories and the JSON report, for the fuzzy cascade, the tuned pair, FLC_T
    alone and user FLL files, under both dynamics."""
    from truck_env.fuzzy import FuzzyController

    name, suite = _fused_suites()[which]
    ft, fc = tmp_path / "t.fll", tmp_path / "c.fll"
    ft.write_text(FuzzyController.default("flc_t", "tuned").to_fll())
    fc.write_text(FuzzyController.default("flc_c", "tuned").to_fll())
    pols = resolve_policies(
        ["fuzzy", "flc-t"], compare_with=["fuzzy", "fuzzy-tuned", "flc-t"], fll_t=str(ft),
        fll_c=str(fc),
    )  # fmt: skip
    assert all(p.rust is not None for p in pols)
    kw = dict(dynamics=("paper", "kinematic"), tolerance=tolerance, progress=False)
    paths = name == "grid"
    per_step = evaluate(pols, suite, backend="vector", record_paths=paths, **kw)
    fused = evaluate(pols, suite, backend="auto", record_paths=paths, **kw)
    if paths:
        for a, b in zip(per_step["policies"], fused["policies"], strict=True):
            pa, pb = a.pop("_paths"), b.pop("_paths")
            assert len(pa) == len(pb) == len(suite.cases)
            for u, v in zip(pa, pb, strict=True):
                assert u.dtype == v.dtype and u.shape == v.shape
                assert u.tobytes() == v.tobytes()
    for a, b in zip(per_step["policies"], fused["policies"], strict=True):
        for ra, rb in zip(a["episodes"], b["episodes"], strict=True):
            assert ra == rb
            assert math.copysign(1, ra["path_length"]) == math.copysign(1, rb["path_length"])
            assert ra["path_length"].hex() == rb["path_length"].hex()
    assert json.dumps(per_step) == json.dumps(fused)
    outcomes = {r["outcome"] for p in fused["policies"] for r in p["episodes"]}
    if tolerance == "strict":  # at standard the controllers dock (nearly) every case
        assert len(outcomes) >= 2, outcomes


def test_fused_backend_is_chosen_only_for_rust_side_policies(monkeypatch):
    from truck_env.benchmark import runner

    suite = make_suite("paper")
    (p,) = resolve_policies(["fuzzy"])
    calls = []
    real = runner._run_vector
    monkeypatch.setattr(runner, "_run_vector", lambda *a: calls.append(1) or real(*a))
    fused, _ = run_episodes(p, suite.cases, progress=False)
    assert calls == []
    per_step, _ = run_episodes(p, suite.cases, backend="vector", progress=False)
    assert calls == [1] and fused == per_step
    assert run_episodes(p, suite.cases, backend="fused", progress=False)[0] == fused
    plain = runner.Policy("zero", "steer", lambda obs: np.zeros((len(obs), 1)))
    run_episodes(plain, suite.cases, progress=False)
    assert calls == [1, 1]
    with pytest.raises(ValueError, match="fused"):
        run_episodes(plain, suite.cases, backend="fused", progress=False)
    with pytest.raises(ValueError, match="unknown backend"):
        run_episodes(p, suite.cases, backend="gpu", progress=False)


def test_fused_bad_input_is_a_typed_error():
    from truck_env import _core
    from truck_env.config import make_config

    (p,) = resolve_policies(["fuzzy"])
    cfg, cases = make_config(), make_suite("paper").cases
    with pytest.raises(ValueError, match="x = 500"):
        run_episodes(p, np.array([[500.0, 100.0, 0.0, 0.0]]), progress=False)
    with pytest.raises(ValueError, match="y"):
        p.rust.run_episodes(cfg, np.zeros((2, 4)), "setpoint")
    with pytest.raises(ValueError, match="action_mode"):
        p.rust.run_episodes(cfg, cases, "sideways")
    core = _core.FuzzyPolicy(_core.Engine.default("flc_t"), _core.Engine.default("flc_c"))
    with pytest.raises(ValueError, match="output"):
        core.run_episodes(cfg, cases, "setpoint", "gamma")
    with pytest.raises(ValueError, match="shape"):
        core.run_episodes(cfg, np.zeros((2, 3)), "setpoint", "beta")
    with pytest.raises(ValueError, match="FLL|line"):
        core.run_episodes(cfg, cases, "setpoint", "beta", flc_c_fll="not fll")
    with pytest.raises(ValueError, match="num_envs"):
        core.run_episodes(cfg, np.zeros((0, 4)), "setpoint", "beta")


def test_fuzzy_with_user_flc_c_matches_default(tmp_path):
    from truck_env.fuzzy import FuzzyController

    f = tmp_path / "my_flc_c.fll"
    f.write_text(FuzzyController.default("flc_c").to_fll())
    suite = make_suite("grid")
    base, mine = resolve_policies(["fuzzy"], compare_with=["fuzzy"], fll_c=str(f))
    assert mine.name == "fuzzy[my_flc_c]" and mine.mode == "setpoint"
    rep = evaluate([base, mine], suite, progress=False)
    # The user's FLC_C runs as the env's inner loop: the same file gives the same episodes.
    assert rep["policies"][0]["episodes"] == rep["policies"][1]["episodes"]


def test_callable_policy_and_bad_actions(tmp_path, monkeypatch):
    (tmp_path / "mypol.py").write_text(
        "import numpy as np\n"
        "def straight(obs):\n    return np.zeros((len(obs), 1))\n"
        "def flat(obs):\n    return np.zeros(len(obs))\n"
        "def wrong(obs):\n    return np.zeros((len(obs), 2))\n"
    )
    monkeypatch.chdir(tmp_path)
    a, b = resolve_policies(["mypol:straight", "mypol:flat"], mode="steer")
    rep = evaluate([a, b], make_suite("paper"), progress=False)
    assert rep["policies"][0]["episodes"] == rep["policies"][1]["episodes"]
    (w,) = resolve_policies(["mypol:wrong"])
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        evaluate([w], make_suite("paper"), progress=False)


def test_report_schema_and_formats():
    rep = evaluate(
        resolve_policies(["flc-t"], compare_with=["fuzzy"]),
        make_suite("paper"),
        dynamics=["paper", "kinematic"],
        progress=False,
    )
    assert rep["schema"] == SCHEMA == "truck-env/eval/1"
    assert set(rep) == {"schema", "suite", "config", "policies", "comparisons"}
    assert set(rep["suite"]) == {"name", "version", "params", "n", "cases"}
    assert {"dynamics", "tolerance", "tol_x", "tol_alpha", "max_steps"} <= set(rep["config"])
    assert [(r["name"], r["dynamics"]) for r in rep["policies"]] == [
        ("fuzzy", "paper"), ("flc-t", "paper"), ("fuzzy", "kinematic"), ("flc-t", "kinematic"),
    ]  # fmt: skip
    for r in rep["policies"]:
        assert {"name", "kind", "mode", "dynamics", "metrics", "episodes"} <= set(r)
        assert len(r["episodes"]) == 3
    assert [(c["baseline"], c["policy"], c["dynamics"]) for c in rep["comparisons"]] == [
        ("fuzzy", "flc-t", "paper"), ("fuzzy", "flc-t", "kinematic"),
    ]  # fmt: skip
    json.dumps(rep)
    table = format_table(rep)
    assert "flc-t vs fuzzy (paper)" in table and "McNemar" in table
    md = format_markdown(rep)
    assert md.startswith("## truck-env eval: paper") and "| fuzzy | paper |" in md


def test_strict_tolerance_docks_no_more():
    suite = make_suite("grid")
    pol = resolve_policies(["fuzzy"])
    std = evaluate(pol, suite, progress=False)["policies"][0]["metrics"]
    strict = evaluate(pol, suite, tolerance="strict", progress=False)
    assert strict["config"]["tol_x"] == 0.5 and strict["config"]["tol_alpha"] == 2.0
    assert strict["policies"][0]["metrics"]["successes"] <= std["successes"]
    short = evaluate(pol, suite, max_steps=50, progress=False)["policies"][0]["metrics"]
    assert short["outcome_counts"]["truncated"] == 135


# --------------------------------------------------------------------------- CLI


def run_cli(capsys, *args):
    rc = cli.main(["eval", "--no-progress", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_end_to_end_paper(capsys, tmp_path):
    j, md, plots = tmp_path / "r.json", tmp_path / "r.md", tmp_path / "plots"
    rc, out, err = run_cli(
        capsys, "--policy", "fuzzy", "--suite", "paper", "--json", str(j),
        "--markdown", str(md), "--plot", str(plots),
    )  # fmt: skip
    assert rc == 0, err
    assert "suite paper (paper/1, 3 cases)" in out and "fuzzy" in out
    rep = json.loads(j.read_text())
    assert rep["schema"] == "truck-env/eval/1"
    assert rep["suite"]["cases"] == [[80, 180, 60, 30], [-40, 170, 20, 15], [-60, 120, 30, 0]]
    assert rep["policies"][0]["metrics"]["n"] == 3
    assert "_paths" not in rep["policies"][0]
    assert md.read_text().startswith("## truck-env eval")
    assert (plots / "trajectories_paper_paper.png").stat().st_size > 1000


def test_cli_grid_success_map(capsys, tmp_path):
    rc, out, err = run_cli(capsys, "--suite", "grid", "--compare", "fuzzy", "--policy", "flc-t",
                           "--plot", str(tmp_path))  # fmt: skip
    assert rc == 0, err
    assert "135 cases" in out and "flc-t vs fuzzy" in out
    assert (tmp_path / "outcomes_grid_fuzzy_paper.png").is_file()
    assert (tmp_path / "outcomes_grid_flc-t_paper.png").is_file()


def test_cli_gate_exit_codes(capsys, tmp_path, monkeypatch):
    # Thresholds around the measured rate, so the test does not depend on controller tuning.
    # The hard suite, where the baseline docks some cases and misses others.
    suite = ("--suite", "hard", "--episodes", "300")
    rate = evaluate(resolve_policies(["fuzzy"]), make_suite("hard", episodes=300), progress=False)
    r = rate["policies"][0]["metrics"]["success_rate"]
    assert 0 < r < 1
    rc, _, err = run_cli(capsys, *suite, "--min-success", f"{r - 0.01:.4f}")
    assert rc == 0 and err == ""
    rc, _, err = run_cli(capsys, *suite, "--min-success", f"{r + 0.01:.4f}")
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "fuzzy (paper)" in lines[0] and f"{r:.3f}" in lines[0]
    rc, _, err = run_cli(capsys, "--suite", "grid", "--min-success", "1.0")
    assert rc == 0, err  # the baseline docks every grid case
    # Only the failing policy is named: a controller that never steers docks nothing here.
    (tmp_path / "nosteer.py").write_text(
        "import numpy as np\ndef act(obs):\n    return np.zeros((len(obs), 1))\n"
    )
    monkeypatch.chdir(tmp_path)
    rc, _, err = run_cli(capsys, "--suite", "paper", "--policy", "nosteer:act", "--mode",
                         "steer", "--min-success", "0.01")  # fmt: skip
    assert rc == 1 and "nosteer:act (paper) 0.000" in err
    rc, _, err = run_cli(capsys, "--suite", "paper", "--min-success", "0")
    assert rc == 0
    assert "min-success" in one_line_error(capsys, "--suite", "paper", "--min-success", "1.5")


def one_line_error(capsys, *args) -> str:
    rc, _, err = run_cli(capsys, *args)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("truck-env: error: ")
    return lines[0]


def test_cli_bad_suite_file(capsys, tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("x,y,alpha,beta\n0,100,0,0\n0,100,0,120\n")
    msg = one_line_error(capsys, "--suite-file", str(p))
    assert f"{p}:3:" in msg and "beta = 120" in msg
    assert "not found" in one_line_error(capsys, "--suite-file", str(tmp_path / "none.csv"))


def test_cli_missing_model(capsys, tmp_path):
    msg = one_line_error(capsys, "--model", str(tmp_path / "nope.zip"))
    assert "model file not found" in msg and "nope.zip" in msg


def test_cli_bad_model_file(capsys, tmp_path):
    p = tmp_path / "junk.zip"
    p.write_bytes(b"not a zip")
    assert "cannot load" in one_line_error(capsys, "--model", str(p), "--algo", "ppo")


def test_cli_unknown_policy(capsys):
    assert "unknown policy 'nope'" in one_line_error(capsys, "--policy", "nope")
    assert "cannot import module" in one_line_error(capsys, "--policy", "no_such_mod_xyz:f")
    assert "has no attribute" in one_line_error(capsys, "--policy", "math:nothing")
    assert "--fll-t file not found" in one_line_error(capsys, "--fll-t", "/nonexistent.fll")


def test_cli_sb3_model(capsys, tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from truck_env.env import TruckTrailerEnv

    model = sb3.PPO("MlpPolicy", TruckTrailerEnv(action_mode="setpoint"), n_steps=32,
                    batch_size=32, n_epochs=1, seed=0, device="cpu")  # fmt: skip
    path = tmp_path / "tiny.zip"
    model.save(path)
    rc, out, err = run_cli(capsys, "--model", str(path), "--suite", "paper", "--compare", "fuzzy",
                           "--json", str(tmp_path / "r.json"))  # fmt: skip
    assert rc == 0, err
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["policies"][1]["name"] == "model:tiny"
    assert rep["policies"][1]["source"]["algo"] == "PPO"
    assert rep["policies"][1]["mode"] == "setpoint"


def test_cli_video_records_one_mp4_per_case(capsys, tmp_path):
    rc, out, err = run_cli(capsys, "--suite", "paper", "--policy", "flc-t", "--video",
                           str(tmp_path), "--video-episodes", "2")  # fmt: skip
    assert rc == 0, err
    files = sorted(tmp_path.glob("*.mp4"))
    assert [f.name for f in files] == [
        "flc-t-paper-case0-episode-0.mp4",
        "flc-t-paper-case1-episode-0.mp4",
    ]
    import imageio

    frames = sum(1 for _ in imageio.get_reader(files[0]))
    assert frames > 100  # one frame per step of the fig9 episode (about 230 steps)


def test_cli_video_without_moviepy_is_a_one_line_error(capsys, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "moviepy", None)
    rc, _, err = run_cli(capsys, "--suite", "paper", "--video", str(tmp_path))
    assert rc == 2 and "moviepy" in err and len(err.strip().splitlines()) == 1


def test_paper_without_matplotlib_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    # The light install (./scripts/run's venv) has no matplotlib: the PNGs need the plot extra.
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name)
    )
    assert cli.main(["paper", "--out", str(tmp_path / "png")]) == 2
    assert capsys.readouterr().err.strip() == (
        "truck-env: error: truck-env paper saves PNGs with matplotlib: pip install "
        "'truck-env[plot]' (or --no-plot to print only)"
    )
    assert not (tmp_path / "png").exists()


def test_rust_records_equal_the_python_record_builder():
    # ``_records`` (Rust) against ``_record`` (the Python builder the runners had) on
    # drawn values, a start on the dock (path_ratio None) and every outcome code.
    from truck_env import _core
    from truck_env.benchmark.runner import _records
    from truck_env.config import OUTCOMES

    def _record(i, start, outcome, steps, final, path_length):
        # The record format, as the runners' Python builder made it before the Rust one.
        x0, y0 = start[0], start[1]
        straight = math.hypot(x0, y0)
        xf, yf, af = final[0], final[1], final[2]
        return {
            "case": int(i),
            "start": [float(v) for v in start],
            "outcome": str(outcome),
            "steps": int(steps),
            "final": [float(v) for v in final],
            "path_length": float(path_length),
            "path_ratio": float(path_length / straight) if straight > 0 else None,
            "docking_error": float(math.sqrt(xf * xf + yf * yf + af * af)),
        }

    rng = np.random.default_rng(5)
    n = 500
    cases = rng.uniform(-100, 100, (n, 4))
    cases[0, :2] = 0.0
    codes = rng.integers(0, len(OUTCOMES), n).astype(np.uint8)
    steps = rng.integers(0, 1000, n)
    final = rng.normal(0, 3, (n, 4))
    length = rng.uniform(0, 500, n)
    got = _records(cases, codes, steps, final, length)
    want = [
        _record(i, cases[i], OUTCOMES[codes[i]], steps[i], final[i], length[i]) for i in range(n)
    ]
    assert got == want
    assert [list(r) for r in got[:1]] == [list(want[0])]  # same keys, same order
    assert got[0]["path_ratio"] is None
    assert all(type(r["steps"]) is int and type(r["case"]) is int for r in got)
    with pytest.raises(ValueError, match="codes must have shape"):
        _core.episode_records(cases, codes[:-1], steps, final, length, length)
    with pytest.raises(ValueError, match="is no outcome"):
        _core.episode_records(cases, np.full(n, 200, dtype=np.uint8), steps, final, length, length)
