"""The reference planner (truck_core::planner) as a policy, and `truck-env certify`."""

import base64
import json

import numpy as np
import pytest

from truck_env import TruckTrailerEnv, cli
from truck_env.benchmark import labels as lab
from truck_env.benchmark import make_suite, resolve_policies
from truck_env.benchmark.runner import evaluate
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


@pytest.mark.parametrize("mode", ["steer", "setpoint"])
def test_fused_planner_episodes_equal_the_per_step_runners(mode):
    # Whole episodes in Rust (the planner's follower acting on the running envs each step)
    # against the vector and single-env runners calling predict: the same records and paths.
    from truck_env.benchmark.resolve import planner_policy
    from truck_env.benchmark.runner import run_episodes

    cases = make_suite("hard", episodes=24, seed=5).cases
    got = {}
    for backend in ("fused", "vector", "single"):
        policy = planner_policy(mode)
        got[backend] = run_episodes(policy, cases, backend=backend, record_paths=True)
    (recs, paths) = got["fused"]
    assert any(r["outcome"] != "docked" for r in recs) or len(recs) == 24
    for other in ("vector", "single"):
        assert got[other][0] == recs, other
        for a, b in zip(got[other][1], paths, strict=True):
            assert np.array_equal(a, b)
    # auto picks the fused path for the planner now; the mode must be the planner's.
    assert planner_policy(mode).rust is not None
    other_mode = "setpoint" if mode == "steer" else "steer"
    with pytest.raises(ValueError, match="plans in action_mode"):
        planner_policy(mode).rust.run_episodes(TruckTrailerEnv().config, cases, other_mode)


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
    data["counts"]["dockable"] -= 1  # counts must agree with the labels
    data["counts"]["infeasible"] += 1
    out.write_text(json.dumps(data))
    assert cli.main(["certify", "--verify", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["truck-env: case 0: the infeasibility proof does not hold"]


#: A coarse value table (builds in well under a second; the shipped one is finer).
COARSE = {"steps": 12, "cell_alpha": 0.5, "cell_beta": 1.0, "piece": 2.0}
COARSE_ARGS = (12, 0.5, 1.0, 2.0)


def test_setpoint_proofs_model_flc_c_and_the_30_degree_cap():
    steer = PlannerPolicy("steer")._core
    setpoint = PlannerPolicy("setpoint")._core
    # hard-2000 case 1000: 2.6 from the wall heading out at 69 degrees, hitch at -22. With
    # any steering within +-30 degrees there is no proof in these limits; with FLC_C tracking
    # a setpoint within +-30 degrees there is, and it is not a steer-mode proof.
    start = (-97.39846532502294, 66.30836698742677, 69.3367599561939, -22.00480105743875)
    assert steer.prove_infeasible(start) is None
    proof = setpoint.prove_infeasible(start)
    assert proof is not None and set(proof) <= set("CNS")
    assert setpoint.check_infeasible(start, proof)
    assert not steer.check_infeasible(start, proof)
    assert not setpoint.check_infeasible(start, proof[:-1])
    assert not setpoint.check_infeasible(start, proof.replace("N", "C", 1))
    # A steer-mode proof holds in setpoint mode.
    wall = (97.41, 78.02, -78.52, 8.34)
    assert setpoint.check_infeasible(wall, steer.prove_infeasible(wall))


def test_value_table_leaves_are_rechecked_with_the_table_they_name():
    p = PlannerPolicy("setpoint")._core
    start = (96.0, 100.0, -85.0, 0.0)  # 4 from the wall heading at it
    proof = p.prove_infeasible(start, 8, 200000, COARSE_ARGS)
    assert proof is not None and "V" in proof
    assert p.check_infeasible(start, proof, COARSE_ARGS)
    assert not p.check_infeasible(start, proof)  # no table
    assert not p.check_infeasible((0.0, 100.0, -85.0, 0.0), proof, COARSE_ARGS)
    with pytest.raises(ValueError, match="invalid value table"):
        p.prove_infeasible(start, 8, 1000, (12, 0.0, 1.0, 2.0))
    # Steer mode has no table: a V leaf never holds there.
    s = PlannerPolicy("steer")._core
    assert not s.check_infeasible(start, proof, COARSE_ARGS)


def test_setpoint_certify_proves_with_the_table_and_verify_rechecks_it(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(lab, "PROOF_TABLE", COARSE)
    out, _ = _certify(tmp_path, capsys, "sp.json", "--mode", "setpoint")
    data = json.loads(out.read_text())
    assert data["search"]["infeasibility"]["steering"] == "flc_c"
    assert data["search"]["infeasibility"]["table"] == COARSE
    bad = [c for c in data["cases"] if c["label"] == "infeasible"]
    assert bad and any("V" in c["proof"] for c in bad), data["counts"]
    assert cli.main(["certify", "--verify", str(out)]) == 0
    capsys.readouterr()
    # Another table than the proofs were made with, or none, fails them.
    v = [c["case"] for c in bad if "V" in c["proof"]]
    for table in ({**COARSE, "steps": 1}, None):
        data["search"]["infeasibility"]["table"] = table
        out.write_text(json.dumps(data))
        assert cli.main(["certify", "--verify", str(out)]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"truck-env: case {i}: the infeasibility proof does not hold" for i in v]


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


def test_coached_labels_follow_the_learner_and_check_their_input():
    p = PlannerPolicy("steer")
    env = TruckTrailerEnv(action_mode="steer")
    obs = np.stack([env.reset(options={"state": s})[0] for s in PAPER.cases[:4]])
    lo, c_lo = p.coach(obs, np.full(len(obs), -1.0))
    hi, c_hi = p.coach(obs, np.full((len(obs), 1), 1.0))
    assert lo.shape == hi.shape == (len(obs), 1) and lo.dtype == np.float32
    assert c_lo.dtype == bool and c_lo.all() and c_hi.all()  # the laws dock the paper starts
    assert np.all(lo <= hi) and np.any(lo < hi)
    # A learner already on a docking law's action is told to keep it.
    again, _ = p.coach(obs, lo)
    assert again.tobytes() == lo.tobytes()
    # No law docks with a margin of 1: a full plan's first action, as predict gives.
    full, coached = p.coach(obs, lo, min_margin=1.0)
    p.reset()
    assert not coached.any() and full.tobytes() == p.predict(obs)[0].tobytes()
    with pytest.raises(ValueError, match=f"near must have {len(obs)} rows"):
        p.coach(obs, np.zeros(len(obs) + 1))
    with pytest.raises(ValueError, match="min_margin"):
        p.coach(obs, lo, min_margin=2.0)
    with pytest.raises(ValueError, match="observation must have shape"):
        p.coach(obs[:, :3], lo)
