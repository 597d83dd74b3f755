"""The bad-input matrix: every row is one bad input, what it raises (type and message) or the
documented behaviour, and a check that the process and the env survive it.

docs/reliability.md carries the same matrix as a table.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from truck_env import TruckTrailerEnv
from truck_env.fuzzy import FuzzyController

# ------------------------------------------------------------------------------ actions

# (id, action, exception type, message regex). The env must refuse the action without
# advancing (same state, same step count) and still step with a good action afterwards.
BAD_ACTIONS = [
    ("nan", np.array([np.nan], dtype=np.float32), ValueError, r"action must be finite, got nan"),
    ("inf", np.array([np.inf]), ValueError, r"action must be finite, got inf"),
    ("-inf", [-np.inf], ValueError, r"action must be finite, got -inf"),
    ("None", None, TypeError, r"action must be a float array of shape \(1,\)"),
    ("bool array", np.array([True]), TypeError, r"action must be a float array"),
    ("numeric str", "0.5", TypeError, r"action must be a float array"),
    ("shape (2,)", np.zeros(2), ValueError, r"action must have shape \(1,\), got shape \(2,\)"),
    ("shape (1, 1)", np.zeros((1, 1)), ValueError, r"got shape \(1, 1\)"),
    ("shape (0,)", np.zeros(0), ValueError, r"got shape \(0,\)"),
    ("list of 2", [0.1, 0.2], ValueError, r"got shape \(2,\)"),
    ("non-numeric str", "left", TypeError, r"action must be a float array of shape \(1,\)"),
    ("str array", np.array(["a"]), TypeError, r"action must be a float array"),
    (
        "object array",
        np.array([object()], dtype=object),
        TypeError,
        r"action must be a float array",
    ),
    ("dict", {"a": 1}, TypeError, r"action must be a float array"),
]


@pytest.mark.parametrize(
    ("action", "exc", "message"),
    [pytest.param(a, e, m, id=i) for i, a, e, m in BAD_ACTIONS],
)
def test_bad_action_is_refused_and_the_env_survives(action, exc, message):
    env = TruckTrailerEnv()
    env.reset(seed=1)
    env.step(np.array([0.2], dtype=np.float32))
    before = (env._core.state(), env._core.steps)
    with pytest.raises(exc, match=message):
        env.step(action)
    assert (env._core.state(), env._core.steps) == before
    obs, reward, *_ = env.step(np.array([0.0], dtype=np.float32))
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)


# Accepted actions: each behaves exactly like the float32 array np.array([value]).
GOOD_ACTIONS = [
    ("list [0.5]", [0.5], 0.5),
    ("tuple (0.5,)", (0.5,), 0.5),
    ("python float", 0.5, 0.5),
    ("0-d array", np.array(0.5), 0.5),
    ("float64", np.array([0.5]), 0.5),
    ("float16", np.array([0.5], dtype=np.float16), 0.5),
    ("int array", np.array([1]), 1.0),
    # Finite actions outside [-1, 1] are clipped (the docstring's rule).
    ("clipped 7", np.array([7.0]), 1.0),
    ("clipped -1e308", [-1e308], -1.0),
]


@pytest.mark.parametrize(
    ("action", "same_as"), [pytest.param(a, v, id=i) for i, a, v in GOOD_ACTIONS]
)
def test_accepted_action_is_the_same_as_a_float_array(action, same_as):
    a, b = TruckTrailerEnv(), TruckTrailerEnv()
    a.reset(seed=3)
    b.reset(seed=3)
    ra = a.step(action)
    rb = b.step(np.array([same_as], dtype=np.float32))
    np.testing.assert_array_equal(ra[0], rb[0])
    assert ra[1:4] == rb[1:4]


def test_step_before_reset_and_after_the_end_raise_runtime_error():
    env = TruckTrailerEnv()
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step([0.0])
    env.reset(options={"state": (0.0, 0.5, 0.0, 0.0)})
    *_, terminated, _, info = env.step([0.0])
    assert terminated and info["outcome"] == "docked"
    with pytest.raises(RuntimeError, match=r"the episode has ended: call reset\(\)"):
        env.step([0.0])
    env.reset(seed=0)
    env.step([0.0])


# ------------------------------------------------------------------------------ parameters

NAN = float("nan")
BAD_PARAMS = [
    ("v = 0", {"params": {"v": 0}}, ValueError, r"invalid v = 0: allowed a finite number > 0"),
    ("v < 0", {"params": {"v": -1}}, ValueError, r"invalid v = -1: allowed a finite number > 0"),
    ("v NaN", {"params": {"v": NAN}}, ValueError, r"invalid v = NaN"),
    ("cab_length = 0", {"params": {"cab_length": 0}}, ValueError, r"invalid cab_length = 0"),
    ("cab_length < 0", {"params": {"cab_length": -2}}, ValueError, r"invalid cab_length = -2"),
    (
        "trailer_length inf",
        {"params": {"trailer_length": float("inf")}},
        ValueError,
        r"invalid trailer_length = inf",
    ),
    (
        "trailer_length NaN",
        {"params": {"trailer_length": NAN}},
        ValueError,
        r"invalid trailer_length = NaN",
    ),
    (
        "v > cab_length",
        {"params": {"v": 3.0}},
        ValueError,
        r"invalid v = 3: allowed \(0, cab_length = 2\]",
    ),
    ("unknown param", {"params": {"w": 1}}, ValueError, r"unknown params \['w'\]"),
    ("param str", {"params": {"v": "1"}}, TypeError, r"params.v must be a number, got str"),
    ("param bool", {"params": {"v": True}}, TypeError, r"params.v must be a number, got bool"),
    (
        "params list",
        {"params": [1, 2, 3]},
        TypeError,
        r"params must be a Params, a mapping or None",
    ),
    ("y_max = 0", {"y_max": 0}, ValueError, r"invalid y_max = 0"),
    ("y_max NaN", {"y_max": NAN}, ValueError, r"invalid y_max = NaN"),
    ("tol_x < 0", {"tol_x": -1}, ValueError, r"invalid tol_x = -1"),
    (
        "tol_alpha > 180",
        {"tol_alpha": 200},
        ValueError,
        r"invalid tol_alpha = 200: allowed \[0, 180\]",
    ),
    (
        "max_episode_steps = 0",
        {"max_episode_steps": 0},
        ValueError,
        r"invalid max_episode_steps = 0",
    ),
    (
        "max_episode_steps 2**40",
        {"max_episode_steps": 2**40},
        ValueError,
        r"invalid max_episode_steps = 1099511627776: allowed an integer in \[1, 4294967295\]",
    ),
    (
        "max_episode_steps float",
        {"max_episode_steps": 1.5},
        TypeError,
        r"max_episode_steps must be an integer, got float",
    ),
    ("action_mode", {"action_mode": "drive"}, ValueError, r"unknown action_mode 'drive'"),
    ("dynamics", {"dynamics": "real"}, ValueError, r"unknown dynamics 'real'"),
    ("tolerance", {"tolerance": "loose"}, ValueError, r"unknown tolerance 'loose'"),
    ("render_mode", {"render_mode": "ascii"}, ValueError, r"unknown render_mode 'ascii'"),
    # The options: start, randomize, obs_noise, steer_rate.
    ("start name", {"start": "medium"}, ValueError, r"unknown start 'medium': allowed 'random'"),
    ("start int", {"start": 5}, TypeError, r"start must be 'random', 'hard' or a mapping"),
    ("start key", {"start": {"z": (0, 1)}}, ValueError, r"unknown start keys \['z'\]"),
    (
        "start lo > hi",
        {"start": {"x": (10, -10)}},
        ValueError,
        r"invalid start.x = \(10.0, -10.0\): allowed lo <= hi",
    ),
    (
        "start outside",
        {"start": {"x": (-150, 0)}},
        ValueError,
        r"invalid start x = -150: allowed \[-100, 100\]",
    ),
    (
        "start y = 0",
        {"start": {"y": (0, 10)}},
        ValueError,
        r"invalid start y = 0: allowed \(0, 300\]",
    ),
    (
        "start jackknifed",
        {"start": {"beta": (-95, 0)}},
        ValueError,
        r"invalid start beta = -95: allowed \[-90, 90\]",
    ),
    ("start NaN", {"start": {"x": (NAN, 1)}}, ValueError, r"invalid start.x = \(nan, 1.0\)"),
    ("start str pair", {"start": {"x": "ab"}}, TypeError, r"start.x must be a pair \(lo, hi\)"),
    ("start 3 values", {"start": {"x": (1, 2, 3)}}, ValueError, r"got 3 values"),
    ("start str bound", {"start": {"x": ("a", 2)}}, TypeError, r"start.x must be a number"),
    ("randomize list", {"randomize": [1]}, TypeError, r"randomize must be None or a mapping"),
    ("randomize key", {"randomize": {"mass": (1, 2)}}, ValueError, r"unknown randomize keys"),
    (
        "randomize v = 0",
        {"randomize": {"v": (0, 1)}},
        ValueError,
        r"invalid randomize v = 0: allowed finite bounds > 0",
    ),
    (
        "randomize v > cab",
        {"randomize": {"v": (0.5, 2.5)}},
        ValueError,
        r"invalid randomize v = 2.5: allowed an upper bound <= the smallest cab_length 2",
    ),
    (
        "randomize cab < v",
        {"randomize": {"cab_length": (0.5, 3)}},
        ValueError,
        r"invalid randomize v = 1: allowed an upper bound <= the smallest cab_length 0.5",
    ),
    (
        "randomize lo > hi",
        {"randomize": {"trailer_length": (10, 6)}},
        ValueError,
        r"invalid randomize.trailer_length = \(10.0, 6.0\): allowed lo <= hi",
    ),
    ("randomize inf", {"randomize": {"trailer_length": (1, float("inf"))}}, ValueError, r"finite"),
    (
        "obs_noise < 0",
        {"obs_noise": -1},
        ValueError,
        r"invalid obs_noise x = -1.0: allowed a finite number >= 0",
    ),
    ("obs_noise NaN", {"obs_noise": {"beta": NAN}}, ValueError, r"invalid obs_noise beta = nan"),
    ("obs_noise inf", {"obs_noise": [0, float("inf"), 0, 0]}, ValueError, r"obs_noise y = inf"),
    ("obs_noise 3", {"obs_noise": (1, 2, 3)}, ValueError, r"obs_noise must have 4 sigmas"),
    ("obs_noise key", {"obs_noise": {"z": 1}}, ValueError, r"unknown obs_noise keys \['z'\]"),
    ("obs_noise str", {"obs_noise": "1"}, TypeError, r"obs_noise must be a number, a sequence"),
    ("obs_noise bool", {"obs_noise": True}, TypeError, r"obs_noise must be a number"),
    ("obs_noise str x", {"obs_noise": {"x": "a"}}, TypeError, r"obs_noise.x must be a number"),
    ("steer_rate 0", {"steer_rate": 0}, ValueError, r"invalid steer_rate = 0.0: allowed a finite"),
    ("steer_rate < 0", {"steer_rate": -2}, ValueError, r"invalid steer_rate = -2.0"),
    ("steer_rate NaN", {"steer_rate": NAN}, ValueError, r"invalid steer_rate = nan"),
    ("steer_rate inf", {"steer_rate": float("inf")}, ValueError, r"invalid steer_rate = inf"),
    ("steer_rate str", {"steer_rate": "5"}, TypeError, r"steer_rate must be a number, got str"),
]


@pytest.mark.parametrize(
    ("kwargs", "exc", "message"), [pytest.param(k, e, m, id=i) for i, k, e, m in BAD_PARAMS]
)
def test_bad_parameter_is_refused_by_name(kwargs, exc, message):
    with pytest.raises(exc, match=message):
        TruckTrailerEnv(**kwargs)
    # The native vector env (and so the SB3 adapter, which shares its core) refuses it alike.
    if "render_mode" not in kwargs:
        from truck_env import TruckTrailerVectorEnv

        with pytest.raises(exc, match=message):
            TruckTrailerVectorEnv(2, **kwargs)
    # The same through gymnasium.make (whose own `max_episode_steps` argument is a TimeLimit
    # wrapper's, checked by Gymnasium, so it is left out here).
    if "max_episode_steps" not in kwargs:
        with pytest.raises(exc, match=message):
            gym.make("truck_env/TruckTrailer-v0", **kwargs)


def test_absurd_but_valid_params_end_the_episode_with_finite_numbers():
    # 1e308 is finite and v <= cab_length: accepted; the first step carries the rig far
    # beyond the workspace, and everything returned stays finite (observations clipped).
    env = TruckTrailerEnv(params={"v": 1e308, "cab_length": 1e308, "trailer_length": 1e308})
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step([0.3])
    assert terminated and info["outcome"] in ("missed", "out_of_bounds")
    assert np.all(np.isfinite(obs)) and np.all(np.abs(obs) <= 2.0)
    assert np.isfinite(reward)
    assert all(np.isfinite(info[k]) for k in ("x", "y", "alpha", "beta"))


# ------------------------------------------------------------------------------ initial states

BAD_STATES = [
    ("x outside", (150, 100, 0, 0), ValueError, r"invalid x = 150: allowed \[-100, 100\]"),
    ("y = 0 (docked already)", (0, 0, 0, 0), ValueError, r"invalid y = 0: allowed \(0, 300\]"),
    ("y < 0", (0, -5, 0, 0), ValueError, r"invalid y = -5"),
    ("y > y_max", (0, 301, 0, 0), ValueError, r"invalid y = 301: allowed \(0, 300\]"),
    ("jackknifed", (0, 100, 0, 95), ValueError, r"invalid beta = 95: allowed \[-90, 90\]"),
    ("alpha > 180", (0, 100, 200, 0), ValueError, r"invalid alpha = 200: allowed \[-180, 180\]"),
    ("NaN", (NAN, 100, 0, 0), ValueError, r"invalid x = NaN"),
    ("3 values", (0, 100, 0), ValueError, r"state must have 4 values \(x, y, alpha, beta\), got 3"),
    ("str value", ("a", 100, 0, 0), TypeError, r"state.x must be a number, got str"),
    ("None", None, TypeError, r"state must be a sequence \(x, y, alpha, beta\), got NoneType"),
    ("scalar", 5, TypeError, r"state must be a sequence"),
]


@pytest.mark.parametrize(
    ("state", "exc", "message"), [pytest.param(s, e, m, id=i) for i, s, e, m in BAD_STATES]
)
def test_bad_initial_state_is_refused(state, exc, message):
    env = TruckTrailerEnv()
    env.reset(seed=0)
    before = env._core.state()
    with pytest.raises(exc, match=message):
        env.reset(options={"state": state})
    assert env._core.state() == before  # the running episode is untouched
    env.step([0.0])


@pytest.mark.parametrize(
    "state", [(0, 100, 0, 90), (0, 100, 0, -90), (100, 300, 180, 0), (-100, 1e-9, -180, 0)]
)
def test_boundary_states_are_accepted(state):
    env = TruckTrailerEnv()
    obs, _ = env.reset(options={"state": state})
    assert np.all(np.isfinite(obs))
    env.step([0.0])


def test_bad_reset_options():
    env = TruckTrailerEnv()
    with pytest.raises(TypeError, match=r"options must be a dict, got list"):
        env.reset(options=[1])
    with pytest.raises(
        ValueError, match=r"unknown reset options \['foo'\]: allowed \['state', 'start'\]"
    ):
        env.reset(options={"foo": 1})
    with pytest.raises(ValueError, match=r"'state' and 'start' exclude each other"):
        env.reset(options={"state": (0, 100, 0, 0), "start": "hard"})


BAD_START_OPTIONS = [
    ("name", "easy", ValueError, r"unknown options.start 'easy'"),
    ("type", 3, TypeError, r"options.start must be 'random', 'hard' or a mapping"),
    ("key", {"q": (0, 1)}, ValueError, r"unknown options.start keys \['q'\]"),
    ("lo > hi", {"y": (50, 10)}, ValueError, r"invalid options.start.y = \(50.0, 10.0\)"),
    ("outside", {"y": (10, 400)}, ValueError, r"invalid start y = 400: allowed \[0, 300\]"),
    ("NaN", {"alpha": (NAN, 0)}, ValueError, r"invalid options.start.alpha"),
]


@pytest.mark.parametrize(
    ("start", "exc", "message"), [pytest.param(s, e, m, id=i) for i, s, e, m in BAD_START_OPTIONS]
)
def test_bad_reset_start_is_refused_and_changes_nothing(start, exc, message):
    from truck_env import TruckTrailerVectorEnv

    env = TruckTrailerEnv()
    env.reset(seed=0)
    before = env._core.snapshot()
    with pytest.raises(exc, match=message):
        env.reset(options={"start": start})
    assert env._core.snapshot() == before
    env.step([0.0])
    vec = TruckTrailerVectorEnv(3)
    vec.reset(seed=0)
    with pytest.raises(exc, match=message):
        vec.reset(options={"start": start})
    vec.step(np.zeros((3, 1)))


# ------------------------------------------------------------------------------ seeds

BAD_SEEDS = [
    # Gymnasium's own check (gymnasium.utils.seeding.np_random) raises gymnasium.error.Error.
    ("negative", -1, gym.error.Error, r"Seed must be greater or equal to zero, actual value: -1"),
    ("float", 1.5, gym.error.Error, r"Seed must be a python integer"),
    ("str", "1", gym.error.Error, r"Seed must be a python integer"),
    ("numpy int", np.int64(5), gym.error.Error, r"Seed must be a python integer"),
]


@pytest.mark.parametrize(
    ("seed", "exc", "message"), [pytest.param(s, e, m, id=i) for i, s, e, m in BAD_SEEDS]
)
def test_bad_seed_raises_gymnasiums_error(seed, exc, message):
    env = TruckTrailerEnv()
    with pytest.raises(exc, match=message):
        env.reset(seed=seed)
    env.reset(seed=0)
    env.step([0.0])


@pytest.mark.parametrize("seed", [0, 2**63 - 1, 2**63, 2**64 + 1, 2**128], ids=str)
def test_huge_seeds_are_accepted_and_deterministic(seed):
    # numpy's SeedSequence takes any non-negative Python int.
    a, b = TruckTrailerEnv(), TruckTrailerEnv()
    oa, _ = a.reset(seed=seed)
    ob, _ = b.reset(seed=seed)
    np.testing.assert_array_equal(oa, ob)
    assert np.all(np.isfinite(oa))


def test_distinct_huge_seeds_give_distinct_starts():
    starts = {tuple(TruckTrailerEnv().reset(seed=s)[0]) for s in (2**64, 2**64 + 1, 2**65)}
    assert len(starts) == 3


# ------------------------------------------------------------------------------ FLL files

CONTROLLER = FuzzyController.default("flc_c").to_fll()


def _fll_cases(tmp: Path) -> list[tuple[str, Path, str]]:
    rng = np.random.default_rng(0)
    cases = [
        ("empty", b"", r"line 1: expected `Engine:` first: the text is empty"),
        ("whitespace only", b"\n\n   \n", r"line 1: expected `Engine:` first: the text is empty"),
        (
            "truncated",
            CONTROLLER[: len(CONTROLLER) // 2].encode(),
            r"line \d+: OutputVariable `theta` has no terms",
        ),
        ("random bytes", rng.bytes(256), r"not a text FLL file"),
        ("invalid UTF-8", b"Engine: \xff\xfe\n", r"not a text FLL file \(invalid start byte\)"),
        ("NUL bytes", b"\x00\x00\x00", r"line 1: expected `key: value`"),
        (
            "unknown output term",
            CONTROLLER.replace("then theta is PB", "then theta is XX").encode(),
            r"line \d+: output variable `theta` has no term `XX`",
        ),
        (
            "unknown input term",
            CONTROLLER.replace("if gamma is NB", "if gamma is QQ").encode(),
            r"line \d+: input variable `gamma` has no term `QQ`",
        ),
        (
            "unknown term type",
            CONTROLLER.replace("term: ZE Triangle -1.5 0 1.5", "term: ZE Gaussian 0 1").encode(),
            r"line \d+: term `ZE`: term type `Gaussian` is not supported",
        ),
        ("unknown key", b"Engine: e\nfoo: bar\n", r"line 2: unknown key `foo`"),
        (
            "NaN point",
            CONTROLLER.replace(
                "term: ZE Triangle -1.5 0 1.5", "term: ZE Triangle nan 0 1"
            ).encode(),
            r"line \d+: term `ZE`: `nan` must be a finite number",
        ),
    ]
    out = []
    for i, (name, data, msg) in enumerate(cases):
        p = tmp / f"case{i}.fll"
        p.write_bytes(data)
        out.append((name, p, msg))
    return out


FLL_IDS = [
    "empty",
    "whitespace only",
    "truncated",
    "random bytes",
    "invalid UTF-8",
    "NUL bytes",
    "unknown output term",
    "unknown input term",
    "unknown term type",
    "unknown key",
    "NaN point",
]


@pytest.mark.parametrize("case", FLL_IDS)
def test_bad_fll_file_is_refused_with_path_and_line(tmp_path, case):
    name, path, message = {c[0]: c for c in _fll_cases(tmp_path)}[case]
    with pytest.raises(ValueError, match=re.escape(str(path)) + ": " + message):
        FuzzyController.from_fll(path)
    # The env's inner loop reads the same way.
    with pytest.raises(ValueError, match=message):
        TruckTrailerEnv(action_mode="setpoint", flc_c=path)
    # And the line number is within the file.
    try:
        FuzzyController.from_fll(path)
    except ValueError as e:
        m = re.search(r": line (\d+):", str(e))
        if m:
            n_lines = max(1, len(path.read_bytes().decode("utf-8", "replace").splitlines()))
            assert 1 <= int(m.group(1)) <= n_lines


def test_fll_missing_file_and_wrong_types():
    with pytest.raises(FileNotFoundError, match=r"FLL file not found: /nonexistent/x.fll"):
        FuzzyController.from_fll("/nonexistent/x.fll")
    with pytest.raises(TypeError, match=r"FLL source must be a path or text, got bytes"):
        FuzzyController.from_fll(b"Engine: x")
    for empty in ("", "\n", "   "):
        with pytest.raises(ValueError, match=r"FLL source is empty"):
            FuzzyController.from_fll(empty)


def test_fll_of_the_wrong_shape_for_the_inner_loop():
    with pytest.raises(
        ValueError, match=r"FLC_C needs exactly one input and one output; `FLC_T` has 2 inputs"
    ):
        TruckTrailerEnv(action_mode="setpoint", flc_c=FuzzyController.default("flc_t"))


# ------------------------------------------------------------------------------ SB3 models


def _model_cases(tmp: Path) -> dict[str, tuple[Path, type, str]]:
    corrupt = tmp / "corrupt.zip"
    corrupt.write_bytes(np.random.default_rng(1).bytes(300))
    empty = tmp / "empty.zip"
    empty.write_bytes(b"")
    bad_data = tmp / "bad_data.zip"
    with zipfile.ZipFile(bad_data, "w") as z:
        z.writestr("data", "{not json")
    return {
        "missing": (tmp / "nope.zip", FileNotFoundError, r"model file not found: .*nope.zip"),
        "random bytes": (corrupt, ValueError, r"cannot load .*corrupt.zip as PPO/SAC/TD3/A2C/DDPG"),
        "empty": (empty, ValueError, r"cannot load .*empty.zip as PPO/SAC/TD3/A2C/DDPG"),
        "zip without a model": (bad_data, ValueError, r"cannot load .*bad_data.zip as PPO"),
    }


MODEL_IDS = ["missing", "random bytes", "empty", "zip without a model"]


@pytest.mark.parametrize("case", MODEL_IDS)
def test_bad_model_file_through_the_loader(tmp_path, case):
    pytest.importorskip("stable_baselines3")
    from truck_env.benchmark import resolve_policies

    path, exc, message = _model_cases(tmp_path)[case]
    with pytest.raises(exc, match=message):
        resolve_policies([], models=[str(path)])


@pytest.mark.parametrize("case", MODEL_IDS)
def test_bad_model_file_through_the_cli_returns_2_with_one_line(tmp_path, case, capsys):
    pytest.importorskip("stable_baselines3")
    from truck_env.cli import main

    path, _, message = _model_cases(tmp_path)[case]
    rc = main(["eval", "--model", str(path), "--suite", "paper", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.match(r"truck-env: error: " + message, lines[0]), lines[0]


def test_bad_model_file_cli_process_exit_code(tmp_path):
    # The real process: exit status 2, one line on stderr, no traceback.
    pytest.importorskip("stable_baselines3")
    path, _, message = _model_cases(tmp_path)["random bytes"]
    r = subprocess.run(
        [sys.executable, "-m", "truck_env.cli", "eval", "--model", str(path), "--suite", "paper",
         "--no-progress"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert re.match(r"truck-env: error: " + message, lines[0]), lines[0]
    assert "Traceback" not in r.stderr


# ------------------------------------------------------------------------------ vector env

vector = pytest.importorskip("truck_env.vector")

BAD_BATCH_ACTIONS = [
    ("NaN in one row", np.array([[0.1], [np.nan], [0.0], [0.0]]), ValueError, r"must be finite"),
    ("all inf", np.full((4, 1), np.inf), ValueError, r"must be finite"),
    ("too few rows", np.zeros((3, 1)), ValueError, r"actions must have shape \(4, 1\) or \(4,\)"),
    ("two columns", np.zeros((4, 2)), ValueError, r"actions must have shape \(4, 1\) or \(4,\)"),
    # A scalar is no batch (Gymnasium's SyncVectorEnv raises TypeError too).
    ("scalar", 0.5, TypeError, r"actions must have shape \(4, 1\) or \(4,\), one per sub-env"),
    ("0-d array", np.array(0.5), TypeError, r"one per sub-env, got the scalar"),
    ("str", np.array([["a"]] * 4), TypeError, r"actions must be a float array"),
]


@pytest.mark.parametrize(
    ("actions", "exc", "message"),
    [pytest.param(a, e, m, id=i) for i, a, e, m in BAD_BATCH_ACTIONS],
)
def test_vector_env_refuses_bad_batches_without_stepping(actions, exc, message):
    envs = vector.TruckTrailerVectorEnv(4)
    envs.reset(seed=0)
    envs.step(np.zeros((4, 1), dtype=np.float32))
    before = envs.states().copy()
    with pytest.raises(exc, match=message):
        envs.step(actions)
    # No sub-env moved: the batch is checked before any rig is stepped.
    np.testing.assert_array_equal(envs.states(), before)
    obs, rewards, *_ = envs.step(np.zeros((4, 1), dtype=np.float32))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))


def test_vector_env_bad_construction_and_seeds():
    with pytest.raises(ValueError, match=r"invalid num_envs = 0: allowed an integer >= 1"):
        vector.TruckTrailerVectorEnv(0)
    envs = vector.TruckTrailerVectorEnv(2)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        envs.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match=r"expected 2 seeds, got 1"):
        envs.reset(seed=[1])
    with pytest.raises(gym.error.Error, match=r"Seed must be greater or equal to zero"):
        envs.reset(seed=-1)
    with pytest.raises(ValueError, match=r"invalid beta = 95"):
        envs.reset(options={"state": [[0, 100, 0, 0], [0, 100, 0, 95]]})
    obs, _ = envs.reset(seed=2**64 + 1)
    assert np.all(np.isfinite(obs))
