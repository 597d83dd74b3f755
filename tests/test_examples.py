"""Every script in examples/ runs, in its short mode (``--quick``), and does what it says."""

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script: str, out: Path, *args: str) -> str:
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--quick", "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=900,
        env={"SDL_VIDEODRIVER": "dummy", **os.environ},
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]
    return r.stdout


def test_every_example_is_tested():
    tested = {"train_ppo_setpoint.py", "benchmark_custom_controller.py", "ci_gate.py",
              "render_episode.py", "record_dataset.py"}  # fmt: skip
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_train_ppo_setpoint(tmp_path):
    out = run("train_ppo_setpoint.py", tmp_path)
    assert (tmp_path / "ppo_setpoint.zip").is_file()
    # Both suites' tables compare the agent with the cascade, case by case.
    assert out.count("ppo vs fuzzy (paper)") == 2 and "McNemar" in out


def test_benchmark_custom_controller(tmp_path):
    out = run("benchmark_custom_controller.py", tmp_path)
    assert "proportional vs fuzzy (paper)" in out
    maps = sorted(p.name for p in tmp_path.glob("*.png"))
    assert any("proportional" in m for m in maps) and any("fuzzy" in m for m in maps)


def test_ci_gate(tmp_path):
    out = run("ci_gate.py", tmp_path)
    assert "gate against the baseline: exit 0" in out and "--min-success 0.95: exit 1" in out
    ok = ET.parse(tmp_path / "junit.xml").getroot()
    assert [c.find("failure") for c in ok.iter("testcase")] == [None]
    bad = ET.parse(tmp_path / "junit-failing.xml").getroot()
    (failure,) = [c.find("failure") for c in bad.iter("testcase")]
    assert failure is not None and failure.get("type") == "min-success"


def test_render_episode(tmp_path):
    out = run("render_episode.py", tmp_path)
    assert out.startswith("docked after 232 steps")  # the paper's Fig 9 case
    video = tmp_path / "episode.mp4"
    frames = list(tmp_path.glob("frame_*.png"))
    assert (video.is_file() and video.stat().st_size > 1000) or len(frames) > 10


@pytest.mark.parametrize("policy", ["fuzzy", "planner"])
def test_record_dataset(tmp_path, policy):
    run("record_dataset.py", tmp_path, "--policy", policy)
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["total_episodes"] == 3 and meta["policy"] == policy
    data = np.load(tmp_path / "episodes.npz")
    steps = 0
    import gymnasium as gym

    import truck_env

    env = gym.make(truck_env.ENV_ID, **meta["env_kwargs"])
    for i, seed in enumerate(meta["episode_seeds"]):
        obs, act = data[f"episode_{i}/observations"], data[f"episode_{i}/actions"]
        t = len(act)
        # Minari's layout: T + 1 observations, T of everything else, the end flagged last.
        assert obs.shape == (t + 1, 4) and act.shape == (t, 1)
        assert data[f"episode_{i}/rewards"].shape == (t,)
        ends = data[f"episode_{i}/terminations"] | data[f"episode_{i}/truncations"]
        assert ends[-1] and not ends[:-1].any()
        # Replayable: the recorded seed gives the first observation, the actions the rest.
        first, _ = env.reset(seed=seed)
        assert first.tobytes() == obs[0].tobytes()
        for k in range(t):
            o, *_ = env.step(act[k])
            assert o.tobytes() == obs[k + 1].tobytes()
        steps += t
    assert steps == meta["total_steps"]
