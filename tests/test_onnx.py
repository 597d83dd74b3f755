"""ONNX policies (truck_env.onnx, run by tract in Rust): models built with the ``onnx``
package's helpers alone (no PyTorch) load, act like the graph says, run the same episodes
bit for bit in the single env, the vector env and the fused runner, on 1 and 2 threads and
run to run; bad files are one-line errors (exit 2 from the CLI); an ONNX evaluation imports
no torch."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from truck_env import OnnxPolicy, _core
from truck_env.benchmark import evaluate, make_suite
from truck_env.benchmark.resolve import load_onnx, resolve_policies

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def mlp_weights(seed=0, hidden=16):
    rng = np.random.default_rng(seed)
    w1 = rng.normal(0, 1.0, (4, hidden)).astype(np.float32)
    b1 = rng.normal(0, 0.1, (hidden,)).astype(np.float32)
    w2 = rng.normal(0, 0.5, (hidden, 1)).astype(np.float32)
    return w1, b1, w2


def make_model(
    path, *, op="Tanh", in_shape=("batch", 4), in_type=TensorProto.FLOAT, out_shape=("batch", 1),
    metadata=None, seed=0, n_inputs=1,
):  # fmt: skip
    """A tanh MLP 4 -> 16 -> 1 written with onnx.helper; returns its numpy weights."""
    w1, b1, w2 = mlp_weights(seed)
    nodes = [
        helper.make_node("Gemm", ["obs", "w1", "b1"], ["h"]),
        helper.make_node(op, ["h"], ["z"]),
        helper.make_node("MatMul", ["z", "w2"], ["y"]),
        helper.make_node("Tanh", ["y"], ["action"]),
    ]
    inputs = [helper.make_tensor_value_info("obs", in_type, list(in_shape))]
    if n_inputs == 2:
        inputs.append(helper.make_tensor_value_info("extra", TensorProto.FLOAT, ["batch", 1]))
    graph = helper.make_graph(
        nodes,
        "policy",
        inputs,
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, list(out_shape))],
        [numpy_helper.from_array(w1, "w1"), numpy_helper.from_array(b1, "b1"),
         numpy_helper.from_array(w2, "w2")],
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, dict(metadata or {}))
    Path(path).write_bytes(model.SerializeToString())
    return w1, b1, w2


def numpy_mlp(obs, w):
    w1, b1, w2 = w
    return np.tanh(np.tanh(obs.astype(np.float64) @ w1 + b1) @ w2)


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("onnx") / "mlp.onnx"
    w = make_model(p, metadata={"truck_env.action_mode": "setpoint", "truck_env.dynamics": "paper"})
    return p, w


def test_a_non_torch_model_loads_and_acts_as_its_graph(model_path):
    path, w = model_path
    p = OnnxPolicy(path)
    assert p.mode == "setpoint" and p.metadata["truck_env.dynamics"] == "paper"
    obs = np.random.default_rng(1).uniform(-2, 2, (300, 4)).astype(np.float32)
    a, state = p.predict(obs, state="s", episode_start=None, deterministic=True)
    assert a.shape == (300, 1) and a.dtype == np.float32 and state == "s"
    np.testing.assert_allclose(a, numpy_mlp(obs, w), atol=2e-6)
    assert np.std(a) > 0.1
    one, _ = p.predict(obs[7])
    assert one.shape == (1,) and one[0] == a[7, 0]
    # A row's action does not depend on the rows around it (whole padded blocks).
    rev, _ = p.predict(obs[::-1].copy())
    assert np.array_equal(rev[::-1], a)
    assert p._core.block_rows == 64


def test_bad_files_are_one_line_errors(tmp_path, model_path):
    cases = {
        "corrupt": lambda f: f.write_bytes(b"\x08\x07garbage that is no protobuf" * 3),
        "shape": lambda f: make_model(f, in_shape=("batch", 5)),
        "dtype": lambda f: make_model(f, in_type=TensorProto.DOUBLE),
        "output": lambda f: make_model(f, out_shape=("batch", 2)),
        "operator": lambda f: make_model(f, op="NoSuchOperator"),
        "inputs": lambda f: make_model(f, n_inputs=2),
    }
    want = {
        "corrupt": "not an ONNX model",
        "shape": "(batch, 5); a policy takes one input, observations float32 of shape (n, 4)",
        "dtype": "double",
        "output": "(batch, 2); a policy has one output",
        "operator": "NoSuchOperator",
        "inputs": "2 inputs",
    }
    for name, make in cases.items():
        f = tmp_path / f"{name}.onnx"
        make(f)
        with pytest.raises(ValueError) as e:
            OnnxPolicy(f)
        msg = str(e.value)
        assert "\n" not in msg and msg.startswith(str(f)) and want[name] in msg, (name, msg)
    with pytest.raises(ValueError, match="over the limit of 100 bytes"):
        OnnxPolicy(model_path[0], max_bytes=100)
    with pytest.raises(ValueError, match="contradicts the model's metadata"):
        OnnxPolicy(model_path[0], mode="steer")
    with pytest.raises(ValueError, match="unknown mode"):
        OnnxPolicy(model_path[0], mode="fly")
    with pytest.raises(FileNotFoundError):
        OnnxPolicy(tmp_path / "missing.onnx")
    # The CLI: exit 2 and one line.
    bad = tmp_path / "shape.onnx"
    r = subprocess.run(
        [sys.executable, "-m", "truck_env.cli", "eval", "--model", str(bad), "--suite", "paper"],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "(n, 4)" in r.stderr


def _records(report):
    return [(r["name"], r["dynamics"], r["episodes"]) for r in report["policies"]]


@pytest.mark.parametrize("mode", ["setpoint", "steer"])
def test_fused_vector_and_single_give_the_same_records(tmp_path, mode):
    path = tmp_path / f"{mode}.onnx"
    make_model(path, seed=3, metadata={"truck_env.action_mode": mode})
    pol = load_onnx(str(path), None)
    assert pol.rust is not None and pol.mode == mode and pol.kind == "onnx"
    suite = make_suite("random", episodes=60, seed=2)
    kw = dict(progress=False, max_steps=300, dynamics=("paper", "kinematic"))
    fused = evaluate([pol], suite, backend="fused", **kw)
    vector = evaluate([pol], suite, backend="vector", **kw)
    single = evaluate([pol], suite, backend="single", **kw)
    assert _records(fused) == _records(vector) == _records(single)
    outcomes = {e["outcome"] for r in fused["policies"] for e in r["episodes"]}
    assert len(outcomes) >= 2, outcomes


def test_fused_runs_do_not_depend_on_threads_or_runs(tmp_path):
    path = tmp_path / "m.onnx"
    make_model(path, seed=5)
    p = OnnxPolicy(path)
    cases = make_suite("hard", episodes=1100, seed=0).cases
    cfg = _core.TaskConfig(max_episode_steps=400)
    runs = [
        p._core.run_episodes(cfg, cases, "setpoint", None, False, threshold)
        for threshold in (2**62, 1, 2**62)
    ]
    for r in runs[1:]:
        for a, b in zip(r[:4], runs[0][:4], strict=True):
            assert np.array_equal(a, b)
    # And in processes with 1 and 2 rayon threads: the same report.
    out = []
    for threads in ("1", "2"):
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        r = subprocess.run(
            [sys.executable, "-m", "truck_env.cli", "eval", "--model", str(path), "--suite",
             "hard", "--episodes", "1100", "--json", str(tmp_path / f"{threads}.json"),
             "--no-progress"],
            capture_output=True, text=True, cwd=ROOT, env=env,
        )  # fmt: skip
        assert r.returncode == 0, r.stderr
        out.append(json.loads((tmp_path / f"{threads}.json").read_text())["policies"])
    assert out[0] == out[1]


def test_an_onnx_eval_imports_no_torch(model_path):
    code = (
        "import sys, json\n"
        "from truck_env.cli import main\n"
        f"rc = main(['eval', '--model', {str(model_path[0])!r}, '--policy', "
        f"{str(model_path[0])!r}, '--suite', 'grid', '--episodes', '20', '--no-progress'])\n"
        "assert rc == 0, rc\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('torch', 'stable_baselines3', 'onnx'))\n"
        "print(json.dumps(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == []


def test_resolve_policies_takes_onnx_as_policy_and_model(model_path):
    path = str(model_path[0])
    a, b = resolve_policies([path], models=[path], mode=None)
    assert a.kind == b.kind == "onnx" and a.mode == "setpoint"
    assert b.name == a.name + "#2"
    # Pickled as its path (the distributed runner ships policies).
    import pickle

    q = pickle.loads(pickle.dumps(a.rust))
    obs = np.zeros((3, 4), np.float32)
    assert np.array_equal(q.predict(obs)[0], a.rust.predict(obs)[0])


def test_the_committed_helper_model_is_the_helpers_output(tmp_path):
    # tests/data/onnx_helper_policy.onnx (evaluated by scripts/test-wheel in a venv without
    # torch or onnx) is make_model(seed=11): regenerate it with that call if this fails.
    f = tmp_path / "h.onnx"
    make_model(f, seed=11)
    committed = onnx.load(str(ROOT / "tests/data/onnx_helper_policy.onnx"))
    assert onnx.load(str(f)).graph == committed.graph
    assert OnnxPolicy(ROOT / "tests/data/onnx_helper_policy.onnx").mode == "setpoint"
