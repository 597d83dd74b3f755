"""``truck-env export``: SB3 models and a plain torch module to ONNX; the graph gives
``predict``'s actions under tract; the shipped ``.onnx`` agents equal a fresh export of their
zips (same operators in the same order, same weights, same metadata but the version: the
TorchScript exporter's node names and byte layout may change between torch versions, so the
graphs are compared, not the bytes)."""

import json
from pathlib import Path

import numpy as np
import pytest

from truck_env import OnnxPolicy, _core
from truck_env.cli import main

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")
sb3 = pytest.importorskip("stable_baselines3")
from onnx import numpy_helper  # noqa: E402

from truck_env.benchmark.models import load_sb3_model  # noqa: E402
from truck_env.training.onnx_export import export_onnx  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_RESULTS = json.loads((ROOT / "baselines/results/results.json").read_text())
# Every shipped agent, the from-scratch ones (``*_scratch.zip``) included.
SHIPPED = {
    **_RESULTS["shipped"],
    **{f"{k} (scratch)": v for k, v in _RESULTS.get("shipped_scratch", {}).items() if v["path"]},
}
OBS = np.random.default_rng(7).uniform(-2, 2, (500, 4)).astype(np.float32)


def graph_facts(path):
    m = onnx.load(str(path))
    ops = [n.op_type for n in m.graph.node]
    weights = sorted(
        (tuple(t.dims), numpy_helper.to_array(t).tobytes()) for t in m.graph.initializer
    )
    meta = {p.key: p.value for p in m.metadata_props if p.key != "truck_env.version"}
    return ops, weights, meta


@pytest.mark.parametrize("key", sorted(SHIPPED))
def test_shipped_onnx_equals_a_fresh_export(tmp_path, key):
    info = SHIPPED[key]
    zip_path = ROOT / info["path"]
    shipped = zip_path.with_suffix(".onnx")
    assert shipped.is_file(), f"{shipped} is not committed: truck-env export it"
    fresh = tmp_path / "fresh.onnx"
    export_onnx(zip_path, fresh, mode=info["mode"], algo=info["algo"], dynamics=info["dynamics"])
    assert graph_facts(fresh) == graph_facts(shipped)
    a, b = OnnxPolicy(shipped), OnnxPolicy(fresh)
    assert a.mode == info["mode"] and a.metadata["truck_env.dynamics"] == info["dynamics"]
    assert np.array_equal(a.predict(OBS)[0], b.predict(OBS)[0])
    # And the graph acts as the zip's predict does (to float32 rounding).
    model, _ = load_sb3_model(str(zip_path), info["algo"])
    want = model.predict(OBS, deterministic=True)[0]
    np.testing.assert_allclose(a.predict(OBS)[0], want, rtol=0, atol=1e-5)


@pytest.mark.parametrize("algo", ["PPO", "A2C", "SAC", "TD3", "DDPG"])
def test_every_algorithm_exports_its_deterministic_actor(tmp_path, algo):
    from truck_env import TruckTrailerEnv

    env = TruckTrailerEnv(action_mode="setpoint")
    kw = {"policy_kwargs": {"net_arch": [32, 32]}, "seed": 0, "device": "cpu"}
    if algo in ("SAC", "TD3", "DDPG"):
        kw["buffer_size"] = 100
    model = getattr(sb3, algo)("MlpPolicy", env, **kw)
    # Weights away from their initialisation, so clipping and squashing matter.
    with torch.no_grad():
        for p in model.policy.parameters():
            p.mul_(4.0)
        if algo in ("PPO", "A2C"):  # SB3 starts the action net at gain 0.01
            model.policy.action_net.weight.mul_(200.0)
    out = tmp_path / f"{algo}.onnx"
    meta = export_onnx(model, out, mode="setpoint", algo=algo)
    assert meta["truck_env.algorithm"] == algo and float(meta["max_gap"]) <= 1e-5
    got = OnnxPolicy(out).predict(OBS)[0]
    want = model.predict(OBS, deterministic=True)[0]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    assert np.all(np.abs(got) <= 1.0) and np.std(got) > 0.05
    if algo in ("PPO", "A2C"):
        assert np.mean(np.abs(got) == 1.0) > 0.05  # clipped as predict clips


def test_a_plain_module_exports_and_the_cli_writes_atomically(tmp_path):
    module = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))
    out = tmp_path / "m.onnx"
    export_onnx(module, out, mode="steer", dynamics="kinematic")
    p = OnnxPolicy(out)
    assert p.mode == "steer" and p.metadata["truck_env.dynamics"] == "kinematic"
    with torch.no_grad():
        want = module(torch.as_tensor(OBS)).numpy()
    np.testing.assert_allclose(p.predict(OBS)[0], want, rtol=0, atol=1e-5)
    # A module with another signature is refused, nothing written.
    bad = tmp_path / "bad.onnx"
    with pytest.raises(ValueError, match=r"\(n, 1\)"):
        export_onnx(torch.nn.Linear(4, 2), bad)
    assert not bad.exists()
    # The CLI: a missing directory and a wrong suffix are exit 2.
    assert main(["export", str(ROOT / SHIPPED["steer paper"]["path"]), "/nonexistent/x.onnx"]) == 2
    assert main(["export", str(ROOT / SHIPPED["steer paper"]["path"]), str(tmp_path / "x")]) == 2
    assert _core.ONNX_MODE_KEY == "truck_env.action_mode"
