"""Robustness suites (``truck_env.benchmark.robust``, ``truck-env eval --robust``)."""

from __future__ import annotations

import json

import pytest

from truck_env.benchmark import evaluate, make_suite, resolve_policies
from truck_env.benchmark.robust import (
    NAMES,
    PERTURBATIONS,
    ROBUST_VERSION,
    format_robustness,
    robustness,
    select,
)
from truck_env.cli import main


@pytest.fixture(scope="module")
def suite():
    return make_suite("hard", episodes=60, seed=3)


@pytest.fixture(scope="module")
def fuzzy():
    return resolve_policies(["fuzzy", "flc-t"])


@pytest.fixture(scope="module")
def block(suite, fuzzy):
    nominal = evaluate(fuzzy, suite, progress=False)
    return nominal, robustness(nominal, fuzzy, suite, evaluate=evaluate, progress=False)


def test_the_issue_perturbations_are_there():
    opts = {p.name: p.options for p in PERTURBATIONS}
    assert opts["trailer-6"] == {"params": {"trailer_length": 6.0}}
    assert opts["trailer-10"] == {"params": {"trailer_length": 10.0}}
    assert opts["cab-1.5"] == {"params": {"cab_length": 1.5}}
    assert opts["cab-2.5"] == {"params": {"cab_length": 2.5}}
    assert set(opts["obs-noise"]["obs_noise"]) == {"x", "y", "alpha", "beta"}
    assert opts["steer-rate"]["steer_rate"] > 0
    assert len(set(NAMES)) == len(NAMES)


def test_select():
    assert select(None) == PERTURBATIONS
    assert [p.name for p in select(["steer-rate", "cab-1.5"])] == ["cab-1.5", "steer-rate"]
    with pytest.raises(ValueError, match="unknown perturbation 'nope'"):
        select(["nope"])


def test_one_result_per_policy_and_perturbation(block, suite):
    nominal, rob = block
    assert rob["version"] == ROBUST_VERSION
    assert [p["name"] for p in rob["perturbations"]] == list(NAMES)
    keys = [(r["policy"], r["perturbation"]) for r in rob["results"]]
    assert sorted(keys) == sorted((p, n) for p in ("fuzzy", "flc-t") for n in NAMES)
    for r in rob["results"]:
        assert r["n"] == len(suite)
        assert sum(r["outcome_counts"].values()) == len(suite)
        lo, hi = r["success_ci95"]
        assert lo <= r["success_rate"] <= hi
        assert r["change"] == pytest.approx(r["success_rate"] - r["nominal_success_rate"])
        assert 0.0 <= r["mcnemar"]["p"] <= 1.0
    json.dumps(rob)  # JSON-ready


def test_perturbed_rig_is_the_same_as_evaluating_that_rig(block, suite, fuzzy):
    """A rig perturbation is exactly an evaluation with those params."""
    _, rob = block
    direct = evaluate(fuzzy, suite, params={"trailer_length": 6.0}, progress=False)
    want = {r["name"]: r["metrics"]["success_rate"] for r in direct["policies"]}
    got = {
        r["policy"]: r["success_rate"] for r in rob["results"] if r["perturbation"] == "trailer-6"
    }
    assert got == want


def test_perturbations_change_something(block):
    """Each perturbation changes at least one episode of the cascade on the hard cases (else it
    would not be testing anything)."""
    nominal, _ = block
    suite = make_suite("hard", episodes=60, seed=3)
    pol = resolve_policies(["fuzzy"])
    base = nominal["policies"][0]["episodes"]
    for p in PERTURBATIONS:
        rep = evaluate(pol, suite, progress=False, **p.options)
        eps = rep["policies"][0]["episodes"]
        assert any(
            (a["outcome"], a["steps"], a["final"]) != (b["outcome"], b["steps"], b["final"])
            for a, b in zip(base, eps, strict=True)
        ), p.name


def test_noise_is_seeded(suite):
    pol = resolve_policies(["fuzzy"])
    noise = {"obs_noise": {"x": 1.0, "y": 1.0, "alpha": 2.0, "beta": 2.0}}
    a = evaluate(pol, suite, progress=False, noise_seed=0, **noise)
    b = evaluate(pol, suite, progress=False, noise_seed=0, **noise)
    c = evaluate(pol, suite, progress=False, noise_seed=1, **noise)
    ea, eb, ec = (r["policies"][0]["episodes"] for r in (a, b, c))
    assert ea == eb
    assert ea != ec


def test_format_names_every_perturbation(block):
    nominal, rob = block
    text = format_robustness(rob, nominal)
    for n in NAMES:
        assert n in text
    assert "fuzzy" in text and "flc-t" in text


def test_cli_robust_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(
        [
            "eval", "--suite", "hard", "--episodes", "30", "--robust", "--perturbation",
            "cab-2.5", "--perturbation", "steer-rate", "--no-progress", "--json", str(out),
        ]
    )  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert "robustness" in text and "cab-2.5" in text and "steer-rate" in text
    rob = json.loads(out.read_text())["robustness"]
    assert [p["name"] for p in rob["perturbations"]] == ["cab-2.5", "steer-rate"]
    assert {r["perturbation"] for r in rob["results"]} == {"cab-2.5", "steer-rate"}


def test_cli_perturbation_needs_robust(capsys):
    rc = main(["eval", "--suite", "grid", "--perturbation", "cab-2.5", "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--perturbation needs --robust" in err[0]
