"""`truck-env bench`: its numpy baseline does the same work as the env, and its report holds
what docs/performance.md quotes. No speed is asserted here (speed is read from the bench's
figures)."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from truck_env import _core
from truck_env.fuzzy import FuzzyController
from truck_env.tools import throughput as bench
from truck_env.vector import TruckTrailerVectorEnv


def _state_of(env: bench.NumpyTruckVectorEnv) -> np.ndarray:
    return np.stack([env.x, env.y, np.degrees(env.alpha), np.degrees(env.beta)], axis=1)


def test_numpy_baseline_steps_the_same_dynamics_as_the_core():
    n = 64
    ref = bench.NumpyTruckVectorEnv(n, "steer")
    ref.reset(seed=3)
    env = TruckTrailerVectorEnv(n)
    env.reset(seed=0, options={"state": _state_of(ref)})
    rng = np.random.default_rng(0)
    live = np.ones(n, dtype=bool)
    compared = 0
    for _ in range(60):
        a = rng.uniform(-1.2, 1.2, size=(n, 1))
        obs_r, rew_r, term_r, trunc_r, _ = ref.step(a)
        obs, rew, term, trunc, info = env.step(a)
        # Until an env first ends (the two reset from different RNGs), they agree.
        live &= ~(term | trunc | term_r | trunc_r)
        if not live.any():
            break
        got = np.stack([info["x"], info["y"], info["alpha"], info["beta"]], axis=1)
        np.testing.assert_allclose(got[live], _state_of(ref)[live], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rew[live], rew_r[live], rtol=0, atol=1e-9)
        np.testing.assert_allclose(obs[live], obs_r[live], rtol=0, atol=1e-6)
        compared += int(live.sum())
    assert compared > 30 * n // 2, compared


def test_numpy_baseline_flc_c_is_table_3_up_to_its_sampled_centroid():
    ref = bench.NumpyTruckVectorEnv(1, "setpoint")
    gamma = np.linspace(-70, 70, 281)
    want = FuzzyController.default("flc_c").infer(gamma=gamma).reshape(-1)
    got = ref._flc_c(gamma)
    # 121 samples over [-30, 30]: a 0.5-degree grid.
    assert np.max(np.abs(got - want)) < 0.5


def test_quick_run_reports_the_machine_the_kernel_and_every_target():
    r = bench.run(quick=True, sizes=(1, 16), modes=("steer",))
    assert r["machine"]["batch_kernel"] == _core.BATCH_KERNEL
    assert _core.BATCH_KERNEL in ("avx512", "avx2", "baseline")
    assert r["machine"]["cores"] >= 1
    for key in ("truck gym.make", "truck unwrapped", "cartpole gym.make", "cartpole unwrapped"):
        assert r["single"][key] > 0
    for n in ("1", "16"):
        assert set(r["vector"][n]) == {"truck steer", "numpy steer", "cartpole vector"}
        assert all(v > 0 for v in r["vector"][n].values())
    assert set(r["fuzzy"]) == {"fuzzy steer", "fuzzy setpoint", "fuzzy hitch"}
    e = r["eval"]
    assert e["cases"] == 200 and e["same records"] is True
    assert e["fused episodes/s"] > 0 and e["vector episodes/s"] > 0
    targets = {t["target"]: t for t in r["targets"]}
    assert list(targets)[:3] == [
        "setpoint N=4096 vs steer N=4096",
        "setpoint N=4096 vs numpy steer loop",
        "steer N=4096 vs CartPoleVectorEnv",
    ]
    # No target is a permanent miss: the fused/per-step ratio (both runners make the same Rust
    # FLC calls) is a figure of section (d), not a target.
    assert len(targets) == 8 and "fused eval vs per-step eval (fuzzy)" not in targets
    # The 100k-episode evaluation is not run in quick mode: no ratio, no pass.
    assert r["eval 100k"] is None
    big = targets["100k-episode fuzzy eval vs 5 s"]
    assert math.isnan(big["ratio"]) and big["met"] is False and big["needed"] == 2.0
    assert [t["needed"] for t in r["targets"][:3]] == [0.5, 2.0, 2.0]
    # Sizes that were not run give no ratio, and so no pass.
    t4096 = targets["steer N=4096 vs numpy"]
    assert math.isnan(t4096["ratio"]) and t4096["met"] is False
    t16 = targets["steer N=16 vs numpy"]
    assert t16["ratio"] == pytest.approx(
        r["vector"]["16"]["truck steer"] / r["vector"]["16"]["numpy steer"]
    )
    # --check fails on every measured miss: the targets section's and the ONNX section's.
    every = [*r["targets"], *bench.onnx_targets(r.get("onnx"))]
    assert bench.missed(r) == [t for t in every if t["ratio"] == t["ratio"] and not t["met"]]
    text = bench.report(r)
    assert f"batch kernel {_core.BATCH_KERNEL}" in text
    assert "(d) truck-env eval" in text and "same records: yes" in text
    # Without --check: figures and ratios only, no targets, no ok/MISS marks.
    assert "\ntargets (" not in text and "MISS" not in text and "needs >=" not in text
    # With --check the targets section names the CPU and the kernel, and marks each target
    # ok or MISS, or n/a when this run did not measure it.
    text = bench.report(r, check=True)
    tail = text[text.index("\ntargets (") :]
    assert r["machine"]["cpu"] in tail.splitlines()[1] and _core.BATCH_KERNEL in tail
    marks = [line.split()[0] for line in tail.splitlines()[2:]]
    assert len(marks) == 8 and set(marks) <= {"ok", "MISS", "n/a"}
    assert "n/a  setpoint N=4096 vs steer N=4096" in text  # not run: no ratio
    assert "steer N=16 vs numpy" in text
    json.dumps(r)  # the --json output is plain JSON


def test_eval_100k_times_the_cli_evaluation():
    r = bench.bench_eval_100k(episodes=300)
    assert r["episodes"] == 300 and r["seconds"] > 0 and r["success_rate"] == 1.0
    t = {x["target"]: x for x in bench.targets({"vector": {}, "single": {}, "eval 100k": r})}
    assert t["100k-episode fuzzy eval vs 5 s"]["ratio"] == pytest.approx(5.0 / r["seconds"])


_BENCH_AGAINST = Path(__file__).resolve().parents[1] / "scripts" / "bench-against"


@pytest.mark.parametrize(
    ("env", "args", "message"),
    [
        ({}, ["no-such-commit-0"], "unknown commit 'no-such-commit-0'"),
        ({"ROUNDS": "0"}, [], "ROUNDS must be a positive integer, got '0'"),
        ({"EPISODES": "1e5"}, [], "EPISODES must be a positive integer, got '1e5'"),
    ],
)
def test_bench_against_refuses_bad_input_in_one_line(env, args, message):
    """scripts/bench-against checks its arguments before it builds or runs anything: exit 2
    and one line naming what is wrong."""
    r = subprocess.run(
        ["bash", str(_BENCH_AGAINST), *args],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [f"bench-against: error: {message}"]
    assert r.stdout == ""
