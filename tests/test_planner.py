"""The reference planner (truck_core::planner) as a policy, and `truck-env certify`."""

import base64
import json

import numpy as np
import pytest

from truck_env import TruckTrailerEnv, cli
from truck_env.evaluation import labels as lab
from truck_env.evaluation import make_suite, resolve_policies
from truck_env.evaluation.runner import evaluate
from truck_env.policies import PlannerPolicy

PAPER = make_suite("paper")


def _rollout(policy, start, **env_kw):
    env = TruckTrailerEnv(**env_kw)
    obs, _ = env.reset(options={"state": start})
    actions = []
    while True:
        a = policy.predict(obs)[0]
        actions.append(a.copy())
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            return info["outcome"], np.array(actions)


@pytest.mark.parametrize("mode", ["steer", "setpoint"])
@pytest.mark.parametrize("dynamics", ["paper", "kinematic"])
def test_the_planner_policy_docks_the_paper_starts(mode, dynamics):
    p = PlannerPolicy(mode, dynamics=dynamics)
    for start in PAPER.cases:
        outcome, _ = _rollout(p, tuple(start), action_mode=mode, dynamics=dynamics)
        assert outcome == "docked", (mode, dynamics, start)


def test_the_planner_is_deterministic():
    start = (97.0, 60.0, -60.0, 10.0)  # a side-wall start: the search goes past the laws
    a = PlannerPolicy("steer", seed=3).plan(start)
    b = PlannerPolicy("steer", seed=3).plan(start)
    assert a[1] == b[1] and a[3] == b[3]
    assert a[0].tobytes() == b[0].tobytes()
    # As a policy: the same observations give the same actions, bit for bit.
    o1, acts1 = _rollout(PlannerPolicy("steer"), (-70.0, 150.0, 45.0, -20.0))
    o2, acts2 = _rollout(PlannerPolicy("steer"), (-70.0, 150.0, 45.0, -20.0))
    assert o1 == o2 == "docked"
    assert acts1.tobytes() == acts2.tobytes()


def test_a_plan_replays_bit_for_bit_through_the_env():
    for mode in ("steer", "setpoint"):
        actions, outcome, _, _ = PlannerPolicy(mode, tolerance="strict").plan((-40, 170, 20, 15))
        assert outcome == "docked"
        assert np.all(actions.astype(np.float32).astype(np.float64) == actions)
        env = TruckTrailerEnv(action_mode=mode, tolerance="strict")
        assert lab.replay(env, (-40, 170, 20, 15), actions) == ("docked", len(actions))


def test_the_planner_refuses_other_modes_and_bad_settings():
    with pytest.raises(ValueError, match="steer' and 'setpoint'"):
        PlannerPolicy("hitch")
    with pytest.raises(ValueError, match="budget"):
        PlannerPolicy("steer", budget=-1)
    with pytest.raises(ValueError, match="shape"):
        PlannerPolicy("steer").predict(np.zeros(3))


def test_planner_is_a_named_eval_policy(capsys):
    rc = cli.main(["eval", "--no-progress", "--policy", "planner", "--suite", "paper"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "planner" in out
    rep = evaluate(resolve_policies(["planner"]), PAPER)
    assert rep["policies"][0]["metrics"]["success_rate"] == 1.0
    assert rep["policies"][0]["mode"] == "steer"
    rc = cli.main(["eval", "--policy", "planner", "--dynamics", "both", "--suite", "paper"])
    assert rc == 2 and "one dynamics" in capsys.readouterr().err


# ------------------------------------------------------------------------------ certify


def _certify(tmp_path, capsys, name="labels.json", *extra):
    out = tmp_path / name
    rc = cli.main(["certify", "--suite", "hard", "--episodes", "12", "--out", str(out), *extra])
    text, err = capsys.readouterr()
    assert rc == 0, err
    return out, text


def test_certify_labels_a_small_suite_and_verify_passes(tmp_path, capsys):
    out, text = _certify(tmp_path, capsys)
    data = json.loads(out.read_text())
    assert data["schema"] == "truck-env/labels/1"
    assert data["suite"]["version"] == "hard/1" and data["suite"]["n"] == 12
    assert data["task"] == {
        "dynamics": "paper", "mode": "steer", "tolerance": "standard", "tol_x": 3.0,
        "tol_alpha": 10.0, "max_steps": 1000,
    }  # fmt: skip
    counts = data["counts"]
    assert sum(counts.values()) == 12 and counts["dockable"] >= 11 and counts["infeasible"] == 0
    assert f"{counts['dockable']} dockable" in text
    assert cli.main(["certify", "--verify", str(out)]) == 0
    assert "12 of 12 cases replay as labelled" in capsys.readouterr().out


def test_certify_is_reproducible(tmp_path, capsys):
    a, _ = _certify(tmp_path, capsys, "a.json")
    b, _ = _certify(tmp_path, capsys, "b.json")
    assert a.read_bytes() == b.read_bytes()


def test_a_proof_that_does_not_dock_fails_verify(tmp_path, capsys):
    out, _ = _certify(tmp_path, capsys)
    data = json.loads(out.read_text())
    bad = [c for c in data["cases"] if c["label"] == "dockable"][:2]
    for c in bad:
        k = np.frombuffer(base64.b64decode(c["actions"]), dtype="<i2").copy()
        k[:] = 16384  # full lock all the way: never docks
        c["actions"] = base64.b64encode(k.tobytes()).decode()
    out.write_text(json.dumps(data))
    assert cli.main(["certify", "--verify", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2
    assert all(line.startswith(f"truck-env: case {c['case']}: dockable proof ended") for line, c in
               zip(err, bad, strict=True))  # fmt: skip


def test_a_label_file_for_another_suite_version_or_cases_is_refused(tmp_path, capsys):
    out, _ = _certify(tmp_path, capsys)
    data = json.loads(out.read_text())
    data["suite"]["version"] = "hard/0"
    out.write_text(json.dumps(data))
    assert cli.main(["certify", "--verify", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "suite version hard/0, this truck-env has hard/1" in err[0]
    data["suite"]["version"] = "hard/1"
    data["suite"]["params"]["seed"] = 1
    out.write_text(json.dumps(data))
    assert cli.main(["certify", "--verify", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "other cases" in err[0]
    # eval refuses labels of another suite too.
    _, _ = _certify(tmp_path, capsys, "ok.json")
    rc = cli.main(["eval", "--suite", "paper", "--labels", str(tmp_path / "ok.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "not this run's suite" in err[0]


def test_eval_reports_success_against_the_ceiling(tmp_path, capsys):
    out, _ = _certify(tmp_path, capsys)
    data = json.loads(out.read_text())
    j = tmp_path / "r.json"
    rc = cli.main([
        "eval", "--no-progress", "--policy", "fuzzy", "--suite", "hard", "--episodes", "12",
        "--labels", str(out), "--json", str(j),
    ])  # fmt: skip
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert "certified dockable" in text and "gap to the steer ceiling" in text
    rep = json.loads(j.read_text())
    assert "metrics" in rep["policies"][0]  # the old fields stay
    row = rep["ceiling"]["policies"][0]
    dockable = {c["case"] for c in data["cases"] if c["label"] == "dockable"}
    docked = {e["case"] for e in rep["policies"][0]["episodes"] if e["outcome"] == "docked"}
    assert row["dockable"] == len(dockable)
    assert row["success_on_dockable"] == len(docked & dockable) / len(dockable)
    ceiling = len(dockable) / 12
    rate = rep["policies"][0]["metrics"]["success_rate"]
    assert row["gap_to_ceiling"] == pytest.approx(ceiling - rate)


def test_shipped_labels_are_found_for_their_suite():
    found = lab.shipped(make_suite("hard", 2000, 0))
    tasks = {(d["task"]["dynamics"], d["task"]["mode"], d["task"]["tolerance"]) for _, d in found}
    assert ("paper", "steer", "standard") in tasks
    assert lab.shipped(make_suite("hard", 1999, 0)) == []


def test_infeasibility_proofs_are_found_rechecked_and_refused_when_wrong(tmp_path, capsys):
    p = PlannerPolicy("steer")._core
    wall = (97.41, 78.02, -78.52, 8.34)  # 2.59 from the wall, heading out at 78.5 degrees
    proof = p.prove_infeasible(wall)
    assert proof is not None and "N" in proof
    assert p.check_infeasible(wall, proof)
    assert not p.check_infeasible((90.0, 78.02, -78.52, 8.34), proof)
    assert p.prove_infeasible((0.0, 100.0, 0.0, 0.0), 8, 2000) is None
    # A label file claiming infeasible with a proof that does not hold fails --verify.
    out, _ = _certify(tmp_path, capsys)
    data = json.loads(out.read_text())
    c = data["cases"][0]
    c["label"], c["proof"] = "infeasible", "C"
    out.write_text(json.dumps(data))
    assert cli.main(["certify", "--verify", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["truck-env: case 0: the infeasibility proof does not hold"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["certify", "--suite", "paper"], "--out PATH is required"),
        (["certify", "--suite", "paper", "--out", "x.json", "--budget", "-1"], "invalid budget"),
        (["certify", "--suite", "paper", "--out", "no/such/dir/x.json"], "directory not found"),
        (["certify", "--verify", "missing.json"], "label file not found"),
    ],
)
def test_certify_bad_input_is_one_line_and_exit_2(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
