"""Fuzzy controllers from Python, the policies, setpoint mode and the paper's cases."""

import pickle

import numpy as np
import pytest

from truck_env import TruckTrailerEnv
from truck_env.fuzzy import FuzzyController
from truck_env.policies import CascadedFuzzyPolicy, FLCTPolicy, policy_for_mode
from truck_env.tools.paper_figures import PAPER_CASES, run_paper

TINY = """Engine: tiny
InputVariable: e
  enabled: true
  range: -1.000 1.000
  term: N Triangle -2.000 -1.000 1.000
  term: P Triangle -1.000 1.000 2.000
OutputVariable: u
  enabled: true
  range: -1.000 1.000
  aggregation: Maximum
  defuzzifier: Centroid 100
  default: nan
  term: N Triangle -1.000 -1.000 0.000
  term: P Triangle 0.000 1.000 1.000
RuleBlock: rules
  enabled: true
  conjunction: Minimum
  implication: Minimum
  activation: General
  rule: if e is N then u is N
  rule: if e is P then u is P
"""


def test_defaults_have_the_papers_variables_and_rules():
    t = FuzzyController.default("flc_t")
    c = FuzzyController.default("flc_c")
    assert t.inputs == ["x", "alpha"] and t.output == "beta_ref"
    assert t.input_ranges == {"x": (-100.0, 100.0), "alpha": (-180.0, 180.0)}
    assert t.output_range == (-30.0, 30.0) and len(t.rules) == 35
    assert c.inputs == ["gamma"] and c.output == "theta" and len(c.rules) == 7
    assert c.input_ranges == {"gamma": (-60.0, 60.0)}
    # Table 2, row VE, column CE: ZE; row LB, column LE: PS.
    assert any(
        r.replace("  ", " ") == "if x is LE and alpha is LB then beta_ref is PS" for r in t.rules
    )


def test_infer_scalar_and_batched_agree():
    t = FuzzyController.default("flc_t")
    xs = np.linspace(-100, 100, 7)
    alphas = np.linspace(-90, 90, 7)
    batched = t.infer(x=xs, alpha=alphas)
    assert batched.shape == (7,)
    for x, a, b in zip(xs, alphas, batched, strict=True):
        assert t.infer(x=x, alpha=a) == b
        assert t.infer(x, a) == b


def test_infer_broadcasts_and_reports_firing():
    t = FuzzyController.default("flc_t")
    grid = t.infer(x=np.array([[-50.0], [50.0]]), alpha=np.array([0.0, 10.0, 20.0]))
    assert grid.shape == (2, 3)
    value, fired = t.infer(x=0.0, alpha=0.0, return_fired=True)
    assert fired is True and abs(value) < 1e-9


def test_signs_of_the_baseline():
    t = FuzzyController.default("flc_t")
    c = FuzzyController.default("flc_c")
    assert t.infer(x=50.0, alpha=0.0) > 0 > t.infer(x=-50.0, alpha=0.0)
    assert c.infer(gamma=10.0) > 0 > c.infer(gamma=-10.0)
    # Inputs past the range are clamped to it.
    assert c.infer(gamma=1e6) == c.infer(gamma=60.0)


def test_firing_strengths_shape_and_values():
    c = FuzzyController.default("flc_c")
    s = c.firing_strengths(gamma=0.0)
    assert s.shape == (7,) and s.max() == pytest.approx(1.0)
    assert c.firing_strengths(gamma=np.zeros(5)).shape == (5, 7)
    t = FuzzyController.from_fll(TINY)
    np.testing.assert_allclose(t.firing_strengths(e=0.0), [0.5, 0.5])


def test_user_controller_from_text_and_path(tmp_path):
    t = FuzzyController.from_fll(TINY)
    assert t.name == "tiny" and t.inputs == ["e"]
    assert t.infer(e=0.0) == pytest.approx(0.0)
    assert t.infer(e=1.0) > 0.3
    path = tmp_path / "tiny.fll"
    path.write_text(TINY)
    assert FuzzyController.from_fll(path) == t
    assert FuzzyController.from_fll(str(path)) == t


def test_round_trip_and_pickle():
    for which in ("flc_t", "flc_c"):
        c = FuzzyController.default(which)
        again = FuzzyController.from_fll(c.to_fll())
        assert again == c
        assert pickle.loads(pickle.dumps(c)) == c


def test_bad_fll_gives_the_line_number(tmp_path):
    bad = TINY.replace("term: P Triangle -1.000 1.000 2.000", "term: P Gaussian 0.0 1.0")
    with pytest.raises(ValueError, match=r"line 6\b.*Gaussian"):
        FuzzyController.from_fll(bad)
    path = tmp_path / "bad.fll"
    path.write_text(bad)
    with pytest.raises(ValueError, match=r"bad\.fll: line 6"):
        FuzzyController.from_fll(path)
    with pytest.raises(FileNotFoundError):
        FuzzyController.from_fll(tmp_path / "missing.fll")


def test_infer_rejects_nan_and_wrong_inputs():
    t = FuzzyController.default("flc_t")
    with pytest.raises(ValueError, match="alpha"):
        t.infer(x=0.0, alpha=float("nan"))
    with pytest.raises(TypeError, match="missing"):
        t.infer(x=0.0)


def test_policies_predict_single_and_batched():
    obs = np.array([[0.4, 0.2, 0.1, 0.0], [-0.4, 0.2, -0.1, 0.1]], np.float32)
    for policy in (CascadedFuzzyPolicy(), FLCTPolicy()):
        batch, state = policy.predict(obs)
        assert batch.shape == (2, 1) and batch.dtype == np.float32 and state is None
        single, _ = policy.predict(obs[0])
        assert single.shape == (1,) and single[0] == batch[0, 0]
        assert np.all(np.abs(batch) <= 1)
    with pytest.raises(ValueError, match="shape"):
        FLCTPolicy().predict(np.zeros(3, np.float32))
    assert isinstance(policy_for_mode("steer"), CascadedFuzzyPolicy)
    assert isinstance(policy_for_mode("hitch"), FLCTPolicy)


def test_flct_policy_matches_the_controller():
    t = FuzzyController.default("flc_t")
    obs = np.array([0.35, 0.0, 20.0 / 180.0, 0.0], np.float32)
    (a,), _ = FLCTPolicy().predict(obs)
    expected = t.infer(x=float(obs[0]) * 100.0, alpha=float(obs[2]) * 180.0) / 30.0
    assert a == pytest.approx(expected, abs=1e-6)


def test_setpoint_mode_applies_flc_c():
    env = TruckTrailerEnv(action_mode="setpoint")
    env.reset(options={"state": (0.0, 100.0, 0.0, 0.0)})
    _, _, _, _, info = env.step(np.array([0.5], np.float32))  # beta' = 15, gamma = 15
    theta = FuzzyController.default("flc_c").infer(gamma=15.0)
    assert info["beta"] == pytest.approx(np.degrees(np.arcsin(np.sin(np.radians(theta)) / 2)))


def test_setpoint_mode_with_a_user_inner_loop(tmp_path):
    path = tmp_path / "c.fll"
    path.write_text(FuzzyController.default("flc_c").to_fll())
    a = TruckTrailerEnv(action_mode="setpoint", flc_c=path)
    b = TruckTrailerEnv(action_mode="setpoint")
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    for _ in range(20):
        oa = a.step(np.array([0.2]))[0]
        ob = b.step(np.array([0.2]))[0]
    assert np.array_equal(oa, ob)
    with pytest.raises(ValueError, match="FLC_C"):
        TruckTrailerEnv(action_mode="setpoint", flc_c=FuzzyController.default("flc_t"))


def test_steer_cascade_and_setpoint_flct_agree_on_the_paper_case():
    # The same controller run two ways: the policy computes FLC_C from the observation,
    # the env from the exact state, so they agree to float32 precision.
    runs = {}
    for mode, policy in (("steer", CascadedFuzzyPolicy()), ("setpoint", FLCTPolicy())):
        env = TruckTrailerEnv(action_mode=mode)
        obs, info = env.reset(options={"state": PAPER_CASES["fig10"]})
        while True:
            obs, _, term, trunc, info = env.step(policy.predict(obs)[0])
            if term or trunc:
                break
        runs[mode] = info
    assert runs["steer"]["outcome"] == runs["setpoint"]["outcome"]
    assert runs["steer"]["x"] == pytest.approx(runs["setpoint"]["x"], abs=0.05)


def test_every_paper_case_docks_in_both_runs_with_the_paper_dynamics():
    results = run_paper("paper")
    assert set(results) == {"fig9", "fig10", "fig11"}
    for name, runs in results.items():
        assert len(runs) == 2
        for run in runs:
            x, y, alpha, _ = run.final
            assert run.outcome == "docked", (name, run.label, run.final)
            assert y == 0.0 and abs(x) <= 3.0 and abs(alpha) <= 10.0


def test_paper_command_writes_one_png_per_case(tmp_path, capsys):
    from truck_env.cli import main

    assert main(["paper", "--out", str(tmp_path), "--check"]) == 0
    out = capsys.readouterr().out
    assert out.count("docked") == 6
    for name in ("fig9", "fig10", "fig11"):
        png = tmp_path / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_residual_mode_with_zero_action_is_the_cascade_on_the_exact_state():
    from truck_env.fuzzy import FuzzyController

    t, c = FuzzyController.default("flc_t"), FuzzyController.default("flc_c")
    env = TruckTrailerEnv(action_mode="residual")
    _, info = env.reset(options={"state": PAPER_CASES["fig9"]})
    for _ in range(5):
        beta_ref = t.infer(x=info["x"], alpha=info["alpha"])
        theta = c.infer(gamma=beta_ref - info["beta"])
        b = info["beta"]
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        expected_beta = b + np.degrees(np.arcsin(np.sin(np.radians(theta)) / 2))
        assert info["beta"] == pytest.approx(expected_beta, abs=1e-9)
    # A correction moves the setpoint: +0.2 is 6 degrees more beta'.
    e2 = TruckTrailerEnv(action_mode="residual")
    _, i2 = e2.reset(options={"state": (0.0, 100.0, 0.0, 0.0)})
    _, _, _, _, i2 = e2.step(np.array([0.2], np.float32))
    theta = c.infer(gamma=t.infer(x=0.0, alpha=0.0) + float(np.float32(0.2)) * 30)
    assert i2["beta"] == pytest.approx(np.degrees(np.arcsin(np.sin(np.radians(theta)) / 2)))


def test_residual_zero_docks_every_paper_case():
    for state in PAPER_CASES.values():
        env = TruckTrailerEnv(action_mode="residual")
        env.reset(options={"state": state})
        while True:
            *_, term, trunc, info = env.step(np.zeros(1, np.float32))
            if term or trunc:
                break
        assert info["outcome"] == "docked", (state, info)


def test_fuzzy_policy_acts_on_a_batch_as_row_by_row():
    """``_core.FuzzyPolicy.act`` on a batch (FLC_T and FLC_C through the engines' block
    path, rows grouped by cell) gives the bits of acting on each observation alone: a row's
    action does not depend on the rows around it. (The Rust tests compare the block path
    with the row path itself.)"""
    import numpy as np

    from truck_env import _core

    p = _core.FuzzyPolicy(_core.Engine.default("flc_t"), _core.Engine.default("flc_c"))
    rng = np.random.default_rng(8)
    obs = rng.uniform(-1.3, 1.3, (517, 4)).astype(np.float32)
    obs[:40] *= 0.02  # near the dock: the small cells
    for output in ("theta", "beta"):
        batch = p.act(obs, output)
        rows = np.concatenate([p.act(obs[i : i + 1], output) for i in range(len(obs))])
        assert batch.shape == (517, 1) and batch.dtype == np.float32
        assert np.array_equal(batch.view(np.uint32), rows.view(np.uint32)), output
        assert np.ptp(batch) > 0.5
