"""Tests of `truck-env eval --safe-load` and `truck-env export-safe`
(`truck_env.benchmark.safe_load`): the same actions as SB3's own load, and nothing in an
untrusted archive is ever deserialised."""

from __future__ import annotations

import base64
import io
import json
import os
import pathlib
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import stable_baselines3 as sb3
import torch

from truck_env import cli
from truck_env.benchmark.resolve import load_sb3
from truck_env.benchmark.safe_load import FORMAT, load_safe
from truck_env.env import TruckTrailerEnv

ROOT = Path(__file__).resolve().parents[1]


class WriteFile:
    """Unpickling this writes ``target``: what a hostile model zip would do."""

    def __init__(self, target: Path):
        self.target = target

    def __reduce__(self):
        return (pathlib.Path.write_text, (pathlib.Path(self.target), "pwned"))


def run_cli(capsys, *args):
    rc = cli.main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(capsys, *args) -> str:
    rc, out, err = run_cli(capsys, *args)
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("truck-env: error: ")
    return lines[0]


def subprocess_cli(*args):
    # the interpreter's own truck_env (the dev venv's editable install, or the installed wheel
    # under scripts/test-wheel), never the source tree put first on the path
    env = dict(os.environ)
    return subprocess.run(
        [sys.executable, "-m", "truck_env.cli", *args], capture_output=True, text=True, env=env
    )


@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory):
    """A PPO trained for a few hundred steps in setpoint mode, saved by SB3."""
    d = tmp_path_factory.mktemp("ppo")
    model = sb3.PPO("MlpPolicy", TruckTrailerEnv(action_mode="setpoint"), n_steps=64,
                    batch_size=32, n_epochs=2, seed=0, device="cpu")  # fmt: skip
    model.learn(256)
    path = d / "agent.zip"
    model.save(path)
    return path


def test_export_then_safe_load_gives_the_same_actions(capsys, tmp_path, ppo_zip):
    safe = tmp_path / "agent.zip"  # same stem: same policy name, model:agent
    rc, out, err = run_cli(capsys, "export-safe", str(ppo_zip), str(safe))
    assert rc == 0, err
    with zipfile.ZipFile(safe) as z:
        assert sorted(z.namelist()) == ["manifest.json", "policy.pth"]
        manifest = json.loads(z.read("manifest.json"))
    assert manifest == {
        "format": FORMAT,
        "mode": "setpoint",
        "algo": "PPO",
        "net_arch": {"pi": [64, 64], "vf": [64, 64]},
        "activation": "tanh",
    }
    normal = load_sb3(str(ppo_zip), "PPO", "setpoint")
    safe_p = load_safe(safe)
    assert safe_p.mode == "setpoint" and safe_p.source["safe_load"] is True
    obs = np.random.default_rng(5).uniform(-2, 2, (500, 4)).astype(np.float32)
    a, b = normal.act(obs), safe_p.act(obs)
    assert a.shape == (500, 1) and np.array_equal(a, b)
    assert np.ptp(a) > 0  # a trained policy that does not act constantly
    # The whole benchmark, episode by episode.
    reports = []
    for path, extra in ((ppo_zip, ()), (safe, ("--safe-load",))):
        j = tmp_path / f"r{len(reports)}.json"
        args = ["eval", "--no-progress", "--model", str(path), *extra, "--suite", "random"]
        rc, _, err = run_cli(capsys, *args, "--episodes", "60", "--json", str(j))
        assert rc == 0, err
        reports.append(json.loads(j.read_text()))
    (r0,), (r1,) = reports[0]["policies"], reports[1]["policies"]
    assert r0["name"] == r1["name"] == "model:agent"
    assert r0["episodes"] == r1["episodes"]
    assert r1["source"]["safe_load"] is True


@pytest.mark.parametrize(
    ("algo", "kw", "manifest_extra"),
    [
        ("A2C", {"n_steps": 8, "policy_kwargs": {"net_arch": [32], "activation_fn": torch.nn.ReLU}},
         {"net_arch": [32], "activation": "relu"}),
        ("SAC", {"buffer_size": 100, "policy_kwargs": {"net_arch": [16, 16]}},
         {"net_arch": [16, 16], "activation": "relu", "n_critics": 2, "clip_mean": 2.0}),
        ("TD3", {"buffer_size": 100, "policy_kwargs": {"net_arch": {"pi": [16], "qf": [8, 8]},
                                                         "activation_fn": torch.nn.ELU}},
         {"net_arch": {"pi": [16], "qf": [8, 8]}, "activation": "elu", "n_critics": 2}),
        ("DDPG", {"buffer_size": 100, "policy_kwargs": {"net_arch": [8]}},
         {"net_arch": [8], "activation": "relu", "n_critics": 1}),
    ],
)  # fmt: skip
def test_every_algorithm_round_trips(capsys, tmp_path, algo, kw, manifest_extra):
    model = getattr(sb3, algo)("MlpPolicy", TruckTrailerEnv(action_mode="hitch"), seed=1,
                               device="cpu", **kw)  # fmt: skip
    src, dst = tmp_path / "m.zip", tmp_path / "safe.zip"
    model.save(src)
    rc, _, err = run_cli(capsys, "export-safe", str(src), str(dst), "--algo", algo,
                         "--mode", "hitch")  # fmt: skip
    assert rc == 0, err
    with zipfile.ZipFile(dst) as z:
        manifest = json.loads(z.read("manifest.json"))
    assert manifest == {"format": FORMAT, "mode": "hitch", "algo": algo, **manifest_extra}
    p = load_safe(dst)
    assert p.mode == "hitch"
    obs = np.random.default_rng(2).uniform(-2, 2, (200, 4)).astype(np.float32)
    assert np.array_equal(p.act(obs), model.predict(obs, deterministic=True)[0])


def _rezip(src: Path, dst: Path, drop=(), add=None) -> None:
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for name in zi.namelist():
            if name not in drop:
                zo.writestr(name, zi.read(name))
        for name, data in (add or {}).items():
            zo.writestr(name, data)


def test_flags_declare_the_architecture_without_a_manifest(capsys, tmp_path, ppo_zip):
    # SB3's policy.pth and its plain-text notes alone: the flags say what it is.
    bare = tmp_path / "agent.zip"
    _rezip(ppo_zip, bare, drop=("data", "pytorch_variables.pth", "policy.optimizer.pth"))
    with zipfile.ZipFile(bare) as z:
        assert sorted(z.namelist()) == [
            "_stable_baselines3_version", "policy.pth", "system_info.txt",
        ]  # fmt: skip
    msg = one_line_error(capsys, "eval", "--model", str(bare), "--safe-load", "--suite", "paper")
    assert "no manifest.json: declare the algorithm with --algo" in msg
    p = load_safe(bare, algo="PPO", net_arch=[64, 64], activation="tanh", mode="setpoint")
    obs = np.random.default_rng(3).uniform(-2, 2, (100, 4)).astype(np.float32)
    assert np.array_equal(p.act(obs), load_sb3(str(ppo_zip), "PPO", "setpoint").act(obs))
    # SB3's defaults for the algorithm fill what is not given.
    assert np.array_equal(load_safe(bare, algo="ppo").act(obs), p.act(obs))
    rc, out, err = run_cli(capsys, "eval", "--no-progress", "--model", str(bare), "--safe-load",
                           "--algo", "ppo", "--net-arch", "64,64", "--activation", "tanh",
                           "--suite", "paper")  # fmt: skip
    assert rc == 0, err
    assert "model:agent" in out
    msg = one_line_error(capsys, "eval", "--model", str(bare), "--safe-load", "--algo", "PPO",
                         "--net-arch", "32,32", "--suite", "paper")  # fmt: skip
    assert "policy.pth does not fit the declared PPO net_arch [32, 32] (tanh)" in msg
    msg = one_line_error(capsys, "eval", "--model", str(bare), "--safe-load", "--algo", "SAC",
                         "--suite", "paper")  # fmt: skip
    assert "does not fit the declared SAC" in msg


def test_a_flag_contradicting_the_manifest_is_refused(capsys, tmp_path, ppo_zip):
    safe = tmp_path / "s.zip"
    assert run_cli(capsys, "export-safe", str(ppo_zip), str(safe))[0] == 0
    for flags, what in (
        (("--algo", "SAC"), "--algo SAC contradicts manifest.json's algo PPO"),
        (("--mode", "hitch"), "--mode hitch contradicts manifest.json's mode setpoint"),
        (("--activation", "relu"), "--activation relu contradicts"),
    ):
        msg = one_line_error(capsys, "eval", "--model", str(safe), "--safe-load", *flags,
                             "--suite", "paper")  # fmt: skip
        assert what in msg, msg
    assert "--net-arch needs --safe-load" in one_line_error(
        capsys, "eval", "--model", str(safe), "--net-arch", "64,64", "--suite", "paper"
    )


def _hostile_sb3_zip(src: Path, dst: Path, target: Path) -> None:
    """An SB3 zip whose `data` deserialises a payload that writes ``target``."""
    with zipfile.ZipFile(src) as z:
        data = json.loads(z.read("data"))
    key = next(k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v)
    payload = base64.b64encode(pickle.dumps(WriteFile(target))).decode()
    data[key] = {":type:": "<class 'object'>", ":serialized:": payload}
    _rezip(src, dst, drop=("data",), add={"data": json.dumps(data)})


def test_a_hostile_data_entry_is_refused_and_never_runs(tmp_path, ppo_zip):
    target = tmp_path / "pwned.txt"
    hostile = tmp_path / "hostile.zip"
    _hostile_sb3_zip(ppo_zip, hostile, target)
    r = subprocess_cli("eval", "--no-progress", "--model", str(hostile), "--safe-load",
                       "--suite", "paper")  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"truck-env: error: {hostile}: refused under --safe-load: ")
    assert "'data'" in lines[0] and "cloudpickle" in lines[0]
    assert "truck-env export-safe IN.zip OUT.zip" in lines[0]
    assert not target.exists()
    # The payload is real: the plain load (SB3's) runs it.
    subprocess_cli("eval", "--no-progress", "--model", str(hostile), "--suite", "paper")
    assert target.read_text() == "pwned"


def test_a_pickled_object_in_policy_pth_is_refused_by_weights_only(capsys, tmp_path, ppo_zip):
    target = tmp_path / "pwned.txt"
    safe = tmp_path / "s.zip"
    assert run_cli(capsys, "export-safe", str(ppo_zip), str(safe))[0] == 0
    with zipfile.ZipFile(safe) as z:
        manifest = z.read("manifest.json")
        state = torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    state["extra"] = WriteFile(target)
    buf = io.BytesIO()
    torch.save(state, buf)  # torch.save pickles anything
    hostile = tmp_path / "hostile.zip"
    with zipfile.ZipFile(hostile, "w") as z:
        z.writestr("manifest.json", manifest)
        z.writestr("policy.pth", buf.getvalue())
    r = subprocess_cli("eval", "--no-progress", "--model", str(hostile), "--safe-load",
                       "--suite", "paper")  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "policy.pth is not plain weights: torch.load(weights_only=True) refused it " in lines[0]
    assert "(Unsupported global: GLOBAL " in lines[0]
    assert not target.exists()
    # The same file, unpickled without weights_only, would have written it.
    torch.load(io.BytesIO(buf.getvalue()), weights_only=False)
    assert target.read_text() == "pwned"


@pytest.mark.parametrize(
    ("entries", "what"),
    [
        ({"policy.pth": b"x", "evil.pkl": b"x"}, "it holds 'evil.pkl'"),
        ({"manifest.json": b"{}"}, "no policy.pth"),
        ({"policy.pth": b"x", "manifest.json": b"{not json"}, "manifest.json is not JSON"),
        ({"policy.pth": b"x", "manifest.json": b"[1]"}, "manifest.json is not a JSON object"),
        ({"policy.pth": b"x", "manifest.json": json.dumps({"format": FORMAT, "algo": "PPO",
          "code": "import os"}).encode()}, "unknown keys ['code']"),
        ({"policy.pth": b"x", "manifest.json": json.dumps({"format": "x/1"}).encode()},
         "manifest.json format 'x/1'"),
        ({"policy.pth": b"x", "manifest.json": json.dumps({"format": FORMAT, "algo": "PPO",
          "activation": "os.system"}).encode()}, "unknown activation 'os.system'"),
        ({"policy.pth": b"x", "manifest.json": json.dumps({"format": FORMAT, "algo": "DQN"})
          .encode()}, "unknown algo 'DQN'"),
        ({"policy.pth": b"x", "manifest.json": json.dumps({"format": FORMAT, "algo": "PPO",
          "net_arch": [64, -1]}).encode()}, "invalid net_arch [64, -1] for PPO"),
        ({"policy.pth": b"not a torch file", "manifest.json": json.dumps({"format": FORMAT,
          "algo": "PPO"}).encode()}, "policy.pth is not plain weights"),
    ],
    ids=["extra entry", "no weights", "bad json", "json list", "unknown key", "format",
         "activation", "algo", "net_arch", "not torch"],
)  # fmt: skip
def test_bad_safe_archives_are_one_line_refusals(capsys, tmp_path, entries, what):
    p = tmp_path / "m.zip"
    with zipfile.ZipFile(p, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    msg = one_line_error(capsys, "eval", "--model", str(p), "--safe-load", "--suite", "paper")
    assert msg.startswith(f"truck-env: error: {p}: refused under --safe-load: ")
    assert what in msg, msg


def test_not_a_zip_and_missing_file(capsys, tmp_path):
    p = tmp_path / "junk.zip"
    p.write_bytes(b"not a zip")
    msg = one_line_error(capsys, "eval", "--model", str(p), "--safe-load", "--suite", "paper")
    assert "refused under --safe-load: not a zip archive" in msg
    msg = one_line_error(capsys, "eval", "--model", str(tmp_path / "none.zip"), "--safe-load")
    assert "model file not found" in msg


def test_a_state_dict_of_non_tensors_is_refused(capsys, tmp_path):
    buf = io.BytesIO()
    torch.save({"w": [1, 2, 3]}, buf)
    p = tmp_path / "m.zip"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("policy.pth", buf.getvalue())
    msg = one_line_error(capsys, "eval", "--model", str(p), "--safe-load", "--algo", "PPO")
    assert "policy.pth is not a state_dict (a dict of named tensors)" in msg


def test_export_safe_errors(capsys, tmp_path, ppo_zip):
    msg = one_line_error(capsys, "export-safe", str(ppo_zip), str(tmp_path / "no" / "x.zip"))
    assert "export-safe: directory not found" in msg
    msg = one_line_error(capsys, "export-safe", str(tmp_path / "none.zip"), str(tmp_path / "x"))
    assert "model file not found" in msg
    # A model of other spaces is not a truck-env policy.
    import gymnasium as gym

    other = sb3.PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=16, batch_size=16,
                    device="cpu")  # fmt: skip
    other.save(tmp_path / "pendulum.zip")
    msg = one_line_error(capsys, "export-safe", str(tmp_path / "pendulum.zip"),
                         str(tmp_path / "x.zip"))  # fmt: skip
    assert "are not the env's" in msg
    assert not (tmp_path / "x.zip").exists()


def test_torch_policies_act_on_one_thread_and_restore_the_count(tmp_path, ppo_zip, monkeypatch):
    """A batched matmul's bits depend on torch's thread count (the shipped TD3 agent docked
    0.3245 of steer-rate hard-2000 on two threads, 0.324 on one): SB3 and safe-loaded
    policies act on one thread, whatever the caller set, and give the caller's count back."""
    safe = tmp_path / "agent.zip"
    assert cli.main(["export-safe", str(ppo_zip), str(safe)]) == 0
    obs = np.random.default_rng(2).uniform(-2, 2, (64, 4)).astype(np.float32)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        for policy in (load_sb3(str(ppo_zip), "PPO", "setpoint"), load_safe(safe)):
            seen = []
            linear = torch.nn.functional.linear

            def spy(x, w, b=None, linear=linear, seen=seen):
                seen.append(torch.get_num_threads())
                return linear(x, w, b)

            monkeypatch.setattr(torch.nn.functional, "linear", spy)
            a = policy.act(obs)
            monkeypatch.undo()
            assert seen and set(seen) == {1}, (policy.name, seen)
            assert torch.get_num_threads() == 2
            assert a.shape == (64, 1) and np.array_equal(a, policy.act(obs))
    finally:
        torch.set_num_threads(before)
