"""The shipped agents (baselines/models/, listed in results.json): each loads with its SB3
class's own ``load`` alone, acts on the plain env's observations, and docks on the cases
RESULTS.md reports it on (a corrupt or mislabelled file would not)."""

import json
from pathlib import Path

import numpy as np
import pytest

from truck_env.benchmark import make_suite, run_episodes, sb3_policy
from truck_env.benchmark.resolve import sb3_class

sb3 = pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]
_RESULTS = json.loads((ROOT / "baselines/results/results.json").read_text())
# the shipped agents, and the from-scratch ones shipped beside them (``*_scratch.zip``)
SHIPPED = {
    **_RESULTS["shipped"],
    **{f"{k} scratch": v for k, v in _RESULTS.get("shipped_scratch", {}).items() if v["path"]},
}


def test_every_shipped_file_is_listed_and_every_listed_file_is_shipped():
    files = {p.name for p in (ROOT / "baselines/models").glob("*.zip")}
    assert files == {Path(info["path"]).name for info in SHIPPED.values()}
    assert {"setpoint paper", "setpoint kinematic", "steer paper", "residual paper"} <= set(SHIPPED)


@pytest.mark.parametrize("key", sorted(SHIPPED))
def test_shipped_agent_loads_alone_acts_and_docks(key):
    info = SHIPPED[key]
    model = getattr(sb3, sb3_class(info["algo"])).load(ROOT / info["path"], device="cpu")
    obs = np.random.default_rng(0).uniform(-2, 2, (16, 4)).astype(np.float32)
    a, _ = model.predict(obs, deterministic=True)
    assert a.shape == (16, 1) and np.all(np.isfinite(a))
    # 40 seeded cases of the default box: each shipped agent docks at least 0.995 of
    # random-2000 in RESULTS.md, so all or all but one of these
    cases = make_suite("random", episodes=40, seed=0).cases
    pol = sb3_policy(model, info["mode"], key)
    records, _ = run_episodes(pol, cases, dynamics=info["dynamics"])
    docked = sum(r["outcome"] == "docked" for r in records)
    assert docked >= 39, f"{key}: {docked} of 40 docked"
