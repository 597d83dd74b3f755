"""Step throughput, side by side, in one process (``truck-env bench``).

(a) one env step through ``gymnasium.make`` and unwrapped, against ``CartPole-v1`` the same
ways; (b) vector steps per second (env-steps, i.e. N per call) at N = 1, 16, 256, 4096 in
``steer`` and ``setpoint`` modes, against Gymnasium's ``CartPoleVectorEnv`` and against
``NumpyTruckVectorEnv``, a plain numpy vectorised implementation of the same paper dynamics
written here as a user would; (c) fuzzy-baseline evaluation throughput (episodes per second);
(d) ``truck-env eval`` of the fuzzy cascade on the same random cases, fused (whole episodes in
Rust, ``backend="fused"``) against the per-step vector runner (``backend="vector"``); (e) in
full runs, ``evaluate()`` of 100,000 random cases. Every figure is the median over repeats, all
in one process. ``--json PATH`` writes them all; ``--check`` also prints the maintainers'
speed targets (``targets``), each ok or MISS, and fails when a measured one is missed.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from truck_env.reporting.report import machine_info

SIZES = (1, 16, 256, 4096)
MODES = ("steer", "setpoint")

# FLC_C of rust_core/controllers/flc_c.fll (Table 3), for the numpy baseline's setpoint mode:
# (kind, points) per term, input gamma in [-60, 60], output theta in [-30, 30].
_FLC_C_IN = [
    ("trap", (-60, -60, -19, -9)), ("tri", (-11, -6, -4)), ("tri", (-6, -2, 0)),
    ("tri", (-1.5, 0, 1.5)), ("tri", (0, 2, 6)), ("tri", (4, 6, 11)),
    ("trap", (9, 19, 60, 60)),
]  # fmt: skip
_FLC_C_OUT = [
    ("trap", (-30, -30, -27, -20)), ("tri", (-22, -18, -9.5)), ("tri", (-11, -5, -1)),
    ("tri", (-3, 0, 3)), ("tri", (1, 5, 11)), ("tri", (9.5, 18, 22)),
    ("trap", (20, 27, 30, 30)),
]  # fmt: skip


def _mf(kind: str, p: tuple, x: np.ndarray) -> np.ndarray:
    if kind == "tri":
        a, b, c = p
        p = (a, b, b, c)
    a, b, c, d = p
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(b > a, (x - a) / (b - a if b > a else 1), 1.0)
        down = np.where(d > c, (d - x) / (d - c if d > c else 1), 1.0)
    return np.clip(np.minimum(up, down), 0.0, 1.0)


class NumpyTruckVectorEnv:
    """The paper's task in plain numpy, vectorised over N rigs, as a user would write it:
    equations (2) to (7) on arrays, the outcome checks (with the dock-line interpolation),
    the shaped reward, observation normalisation and next-step autoreset by masks. The
    ``setpoint`` mode runs FLC_C as a vectorised Mamdani controller with a sampled centroid
    (121 points)."""

    def __init__(self, num_envs: int, action_mode: str = "steer", max_episode_steps: int = 1000):
        self.n = num_envs
        self.mode = action_mode
        self.max_steps = max_episode_steps
        self.v, self.lc, self.lt = 1.0, 2.0, 8.0
        self.rng = np.random.default_rng(0)
        self.grid = np.linspace(-30.0, 30.0, 121)
        self.out_mf = np.stack([_mf(k, p, self.grid) for k, p in _FLC_C_OUT])  # (7, G)

    def _draw(self, k: int) -> np.ndarray:
        lo = np.array([-80.0, 100.0, -60.0, -30.0])
        hi = np.array([80.0, 200.0, 60.0, 30.0])
        s = self.rng.uniform(lo, hi, size=(k, 4))
        s[:, 2:] = np.radians(s[:, 2:])
        return s.T

    def reset(self, seed: int | None = None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.x, self.y, self.alpha, self.beta = self._draw(self.n)
        self.steps = np.zeros(self.n, dtype=np.int64)
        self.prev_done = np.zeros(self.n, dtype=bool)
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        o = np.stack(
            [self.x / 100.0, self.y / 150.0 - 1.0, np.degrees(self.alpha) / 180.0,
             np.degrees(self.beta) / 90.0], axis=1,
        )  # fmt: skip
        return np.clip(o, -2.0, 2.0).astype(np.float32)

    def _flc_c(self, gamma: np.ndarray) -> np.ndarray:
        g = np.clip(gamma, -60.0, 60.0)
        fire = np.stack([_mf(k, p, g) for k, p in _FLC_C_IN])  # (7, N)
        agg = np.max(np.minimum(fire[:, :, None], self.out_mf[:, None, :]), axis=0)  # (N, G)
        den = agg.sum(axis=1)
        theta = np.where(den > 0, (agg * self.grid).sum(axis=1) / np.where(den > 0, den, 1), 0.0)
        return np.clip(theta, -30.0, 30.0)

    def _phi(self, x, y, alpha):
        return -(np.hypot(x, y) / 100.0 + np.abs(x) / 10.0 + np.abs(np.degrees(alpha)) / 90.0)

    def step(self, actions: np.ndarray):
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.n), -1.0, 1.0) * 30.0
        x, y, alpha, beta = self.x, self.y, self.alpha, self.beta
        if self.mode == "setpoint":
            theta = np.radians(self._flc_c(a - np.degrees(beta)))
        else:
            theta = np.radians(a)
        d_c = -self.v * np.cos(theta)  # (2)
        d_t = d_c * np.cos(beta)  # (3)
        x1 = x + d_t * np.sin(alpha)  # (4)
        y1 = y + d_t * np.cos(alpha)  # (5)
        d_alpha = -np.arcsin(np.clip(d_c * np.sin(beta) / self.lt, -1, 1))  # (6)
        beta1 = beta - np.arcsin(np.clip(-self.v * np.sin(theta) / self.lc, -1, 1))  # (7)
        alpha1 = np.angle(np.exp(1j * (alpha + d_alpha)))  # wrap to (-pi, pi]
        crossed = y1 <= 0.0
        f = np.where(crossed, y / np.where(crossed, y - y1, 1.0), 1.0)
        x1 = np.where(crossed, x + f * (x1 - x), x1)
        alpha1 = np.where(crossed, alpha + f * (alpha1 - alpha), alpha1)
        beta1 = np.where(crossed, beta + f * (beta1 - beta), beta1)
        y1 = np.where(crossed, 0.0, y1)
        docked = crossed & (np.abs(x1) <= 3.0) & (np.abs(np.degrees(alpha1)) <= 10.0)
        missed = crossed & ~docked
        jack = ~crossed & (np.abs(np.degrees(beta1)) > 90.0)
        oob = ~crossed & ~jack & ((np.abs(x1) > 100.0) | (y1 > 300.0))
        terminated = crossed | jack | oob
        self.steps += 1
        truncated = ~terminated & (self.steps >= self.max_steps)
        bonus = 10.0 * docked - 5.0 * missed - 10.0 * (jack | oob)
        reward = self._phi(x1, y1, alpha1) - self._phi(x, y, alpha) + bonus
        # Next-step autoreset: envs that ended last step start again, action ignored.
        pd = self.prev_done
        if pd.any():
            s = self._draw(int(pd.sum()))
            x1[pd], y1[pd], alpha1[pd], beta1[pd] = s
            self.steps[pd] = 0
            reward[pd] = 0.0
            terminated[pd] = False
            truncated[pd] = False
        self.x, self.y, self.alpha, self.beta = x1, y1, alpha1, beta1
        self.prev_done = terminated | truncated
        return self._obs(), reward, terminated, truncated, {}


def _median_rate(fn: Callable[[int], None], seconds: float, per_call: int, repeats: int) -> float:
    """Median over `repeats` of env-steps per second of `fn(calls)`, with `calls` calibrated
    so that one repeat takes about `seconds`."""
    calls = 1
    while True:  # warm up and calibrate
        t0 = time.perf_counter()
        fn(calls)
        dt = time.perf_counter() - t0
        if dt >= min(0.05, seconds / 4) or calls >= 1 << 22:
            break
        calls *= 4
    calls = max(1, int(calls * seconds / max(dt, 1e-9)))
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(calls)
        rates.append(calls * per_call / (time.perf_counter() - t0))
    return statistics.median(rates)


def _single_loop(env, actions: list) -> Callable[[int], None]:
    env.reset(seed=0)
    k = len(actions)

    def run(calls: int) -> None:
        for t in range(calls):
            _, _, term, trunc, _ = env.step(actions[t % k])
            if term or trunc:
                env.reset()

    return run


def bench_single(seconds: float, repeats: int) -> dict[str, float]:
    import gymnasium as gym

    import truck_env  # noqa: F401

    rng = np.random.default_rng(0)
    truck_actions = [rng.uniform(-1, 1, size=(1,)).astype(np.float32) for _ in range(1024)]
    cart_actions = [int(a) for a in rng.integers(0, 2, size=1024)]
    out = {}
    for name, make, acts in (
        ("truck gym.make", lambda: gym.make("truck_env/TruckTrailer-v0"), truck_actions),
        ("truck unwrapped", lambda: gym.make("truck_env/TruckTrailer-v0").unwrapped,
         truck_actions),
        ("cartpole gym.make", lambda: gym.make("CartPole-v1"), cart_actions),
        ("cartpole unwrapped", lambda: gym.make("CartPole-v1").unwrapped, cart_actions),
    ):  # fmt: skip
        out[name] = _median_rate(_single_loop(make(), acts), seconds, 1, repeats)
    return out


def _vector_loop(env, actions: np.ndarray) -> Callable[[int], None]:
    env.reset(seed=0)

    def run(calls: int) -> None:
        step = env.step
        for _ in range(calls):
            step(actions)

    return run


def bench_vector(sizes, modes, seconds: float, repeats: int) -> dict[str, dict[str, float]]:
    import gymnasium as gym

    from truck_env.vector import TruckTrailerVectorEnv

    rng = np.random.default_rng(0)
    out: dict[str, dict[str, float]] = {}
    for n in sizes:
        acts = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
        row: dict[str, float] = {}
        for mode in modes:
            try:
                env = TruckTrailerVectorEnv(n, action_mode=mode)
            except (RuntimeError, ValueError) as e:  # setpoint without FLC_C
                print(f"bench: skipping {mode}: {e}", file=sys.stderr)
                continue
            row[f"truck {mode}"] = _median_rate(_vector_loop(env, acts), seconds, n, repeats)
            row[f"numpy {mode}"] = _median_rate(
                _vector_loop(NumpyTruckVectorEnv(n, mode), acts), seconds, n, repeats
            )
        cart = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
        cart_acts = rng.integers(0, 2, size=n).astype(np.int64)
        row["cartpole vector"] = _median_rate(_vector_loop(cart, cart_acts), seconds, n, repeats)
        out[str(n)] = row
    return out


def bench_fuzzy(n: int, episodes: int, repeats: int) -> dict[str, float]:
    """Episodes per second of the fuzzy baselines on a vector env of `n` rigs (hook for the
    evaluation pipeline: this runs the policies directly on the vector env)."""
    try:
        from truck_env.policies import policy_for_mode
    except ImportError:
        return {}
    from gymnasium.vector import AutoresetMode

    from truck_env.vector import TruckTrailerVectorEnv

    out = {}
    for mode in ("steer", "setpoint", "hitch"):
        try:
            policy = policy_for_mode(mode)
            env = TruckTrailerVectorEnv(n, action_mode=mode, autoreset_mode=AutoresetMode.SAME_STEP)
        except Exception as e:  # noqa: BLE001 - the hook must not break the bench
            print(f"bench: skipping fuzzy {mode}: {e}", file=sys.stderr)
            continue
        rates = []
        for r in range(repeats):
            obs, _ = env.reset(seed=r)
            done_count = 0
            t0 = time.perf_counter()
            while done_count < episodes:
                action, _ = policy.predict(obs, deterministic=True)
                obs, _, term, trunc, _ = env.step(action)
                done_count += int(np.count_nonzero(term | trunc))
            rates.append(done_count / (time.perf_counter() - t0))
        out[f"fuzzy {mode}"] = statistics.median(rates)
    return out


def bench_eval(n: int, repeats: int) -> dict[str, Any]:
    """Episodes per second of ``run_episodes`` for the fuzzy cascade on the first ``n`` cases
    of the ``random`` suite: fused (whole episodes in Rust) and per step (the vector runner,
    one call into Rust per step, the policy called from Python), alternating, in this
    process; and whether their records are equal."""
    from truck_env.benchmark.resolve import resolve_policies
    from truck_env.benchmark.runner import run_episodes
    from truck_env.benchmark.suites import make_suite

    cases = make_suite("random", episodes=n).cases
    (policy,) = resolve_policies(["fuzzy"])
    rates: dict[str, list[float]] = {"fused": [], "vector": []}
    records: dict[str, Any] = {}
    for _ in range(repeats):
        for backend in ("fused", "vector"):
            t0 = time.perf_counter()
            records[backend], _ = run_episodes(policy, cases, backend=backend, progress=False)
            rates[backend].append(n / (time.perf_counter() - t0))
    out: dict[str, Any] = {f"{k} episodes/s": statistics.median(v) for k, v in rates.items()}
    out["cases"] = n
    out["same records"] = records["fused"] == records["vector"]
    return out


def bench_eval_100k(episodes: int = 100_000) -> dict[str, Any]:
    """Wall seconds of what ``truck-env eval --policy fuzzy --suite random --episodes
    100000`` does (suite, fused episodes, records, summary), once, in this process."""
    from truck_env.benchmark.resolve import resolve_policies
    from truck_env.benchmark.runner import evaluate
    from truck_env.benchmark.suites import make_suite

    t0 = time.perf_counter()
    suite = make_suite("random", episodes=episodes, seed=0)
    report = evaluate(resolve_policies(["fuzzy"]), suite, progress=False)
    seconds = time.perf_counter() - t0
    (result,) = report["policies"]
    rate = result["metrics"]["success_rate"]
    return {"episodes": episodes, "seconds": seconds, "success_rate": rate}


def run(quick: bool = False, sizes=SIZES, modes=MODES) -> dict[str, Any]:
    repeats = 3 if quick else 7
    seconds = 0.05 if quick else 0.25
    results: dict[str, Any] = {"machine": machine_info(), "quick": quick, "repeats": repeats}
    results["single"] = bench_single(seconds, repeats)
    results["vector"] = bench_vector(sizes, modes, seconds, repeats)
    results["fuzzy"] = bench_fuzzy(256, 256 if quick else 2048, 3 if quick else 5)
    results["eval"] = bench_eval(200 if quick else 2000, 3 if quick else 5)
    # The 100k-episode evaluation (about 17M steps): skipped in quick runs.
    results["eval 100k"] = None if quick else bench_eval_100k()
    results["onnx"] = bench_onnx(200 if quick else 2000, 1 if quick else 3)
    results["targets"] = targets(results)
    return results


def _ratio(a: float | None, b: float | None) -> float:
    return a / b if a and b else math.nan


def targets(r: dict[str, Any]) -> list[dict[str, Any]]:
    """The maintainers' speed targets (``truck-env bench --check``): ratios measured seconds
    apart in one process, so they hold on any machine; a ratio that was not measured is NaN
    and never met."""
    v, s = r["vector"], r["single"]
    big = r.get("eval 100k") or {}
    get = lambda n, k: v.get(str(n), {}).get(k)  # noqa: E731
    rows = [
        ("setpoint N=4096 vs steer N=4096",
         _ratio(get(4096, "truck setpoint"), get(4096, "truck steer")), 0.5),
        ("setpoint N=4096 vs numpy steer loop",
         _ratio(get(4096, "truck setpoint"), get(4096, "numpy steer")), 2.0),
        ("steer N=4096 vs CartPoleVectorEnv",
         _ratio(get(4096, "truck steer"), get(4096, "cartpole vector")), 2.0),
        ("steer N=4096 vs numpy", _ratio(get(4096, "truck steer"), get(4096, "numpy steer")), 2.0),
        ("steer N=16 vs numpy", _ratio(get(16, "truck steer"), get(16, "numpy steer")), 10.0),
        ("setpoint N=4096 vs numpy setpoint",
         _ratio(get(4096, "truck setpoint"), get(4096, "numpy setpoint")), 1.0),
        ("single gym.make vs CartPole gym.make",
         _ratio(s.get("truck gym.make"), s.get("cartpole gym.make")), 1.0),
        # "well under 5 s": at most half of it, i.e. 5 s / wall >= 2.
        ("100k-episode fuzzy eval vs 5 s", _ratio(5.0, big.get("seconds")), 2.0),
    ]  # fmt: skip
    return [
        {"target": name, "ratio": ratio, "needed": need, "met": bool(ratio >= need)}
        for name, ratio, need in rows
    ]


def _fmt(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    for unit, div in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if x >= div:
            return f"{x / div:.2f}{unit}"
    return f"{x:.0f}"


def missed(r: dict[str, Any]) -> list[dict[str, Any]]:
    """The measured targets that were missed (``--check`` fails on them)."""
    ts = [*r["targets"], *onnx_targets(r.get("onnx"))]
    return [t for t in ts if math.isfinite(t["ratio"]) and not t["met"]]


def report(r: dict[str, Any], check: bool = False) -> str:
    m = r["machine"]
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy {m['numpy']}; "
        f"batch kernel {m.get('batch_kernel', '?')}"
        f"{' (quick)' if r['quick'] else ''}; medians of {r['repeats']} repeats",
        "",
        "(a) single env, steps/s",
    ]
    s = r["single"]
    for k, val in s.items():
        lines.append(f"  {k:<22} {_fmt(val):>9}")
    lines.append(
        f"  truck/cartpole: gym.make {_ratio(s['truck gym.make'], s['cartpole gym.make']):.2f}x,"
        f" unwrapped {_ratio(s['truck unwrapped'], s['cartpole unwrapped']):.2f}x"
    )
    lines += ["", "(b) vector env, env-steps/s (N per call)"]
    cols = ["truck steer", "numpy steer", "truck setpoint", "numpy setpoint", "cartpole vector"]
    lines.append(
        "  " + f"{'N':>5} " + " ".join(f"{c:>15}" for c in cols)
        + f" {'steer/np':>9} {'steer/cart':>10} {'setp/np':>8}"
    )  # fmt: skip
    for n, row in r["vector"].items():
        lines.append(
            "  " + f"{n:>5} " + " ".join(f"{_fmt(row.get(c)):>15}" for c in cols)
            + f" {_ratio(row.get('truck steer'), row.get('numpy steer')):>8.1f}x"
            + f" {_ratio(row.get('truck steer'), row.get('cartpole vector')):>9.2f}x"
            + f" {_ratio(row.get('truck setpoint'), row.get('numpy setpoint')):>7.1f}x"
        )  # fmt: skip
    lines += ["", "(c) fuzzy baselines on 256 vector envs, episodes/s"]
    if r["fuzzy"]:
        for k, val in r["fuzzy"].items():
            lines.append(f"  {k:<22} {_fmt(val):>9}")
    else:
        lines.append("  (not available)")
    e = r.get("eval")
    if e:
        lines += [
            "",
            f"(d) truck-env eval, fuzzy cascade, {e['cases']} random cases, episodes/s",
            f"  fused (Rust)           {_fmt(e['fused episodes/s']):>9}",
            f"  per step (vector)      {_fmt(e['vector episodes/s']):>9}",
            f"  fused/per-step {_ratio(e['fused episodes/s'], e['vector episodes/s']):.1f}x; "
            f"same records: {'yes' if e['same records'] else 'NO'}",
            "  (both runners act through the same Rust FLC calls; ./scripts/bench-against"
            " times the 100k-case evaluation against an older commit)",
        ]
    big = r.get("eval 100k")
    if big:
        lines.append(
            f"  evaluate(), {big['episodes']} random cases (suite, fused episodes, records,"
            f" summary): {big['seconds']:.2f} s, success {big['success_rate']:.3f}"
        )
    lines += report_onnx(r.get("onnx"), check)
    if not check:
        return "\n".join(lines)
    lines += ["", f"targets ({m['cpu']}, batch kernel {m.get('batch_kernel', '?')})"]
    for t in r["targets"]:
        if not math.isfinite(t["ratio"]):
            lines.append(f"  n/a  {t['target']:<38}        - (not measured in this run)")
            continue
        mark = "ok  " if t["met"] else "MISS"
        lines.append(f"  {mark} {t['target']:<38} {t['ratio']:>7.2f}x (needs >= {t['needed']}x)")
    return "\n".join(lines)


#: The agent of the ONNX row: the shipped setpoint agent (TD3, paper dynamics).
ONNX_AGENT = "baselines/models/td3_setpoint_paper"

_RSS_CODE = """
import json, resource, sys, time
from truck_env.benchmark.resolve import resolve_policies
from truck_env.benchmark.runner import run_episodes
from truck_env.benchmark.suites import make_suite
kind, spec, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
cases = make_suite("hard", episodes=n, seed=0).cases
if kind == "policy":
    (p,) = resolve_policies([spec])
else:
    (p,) = resolve_policies([], models=[spec], algo="TD3", mode="setpoint")
t0 = time.perf_counter()
records, _ = run_episodes(p, cases, progress=False)
dt = time.perf_counter() - t0
docked = sum(r["outcome"] == "docked" for r in records) / len(records)
print(json.dumps({"seconds": dt, "peak_rss_mb": resource.getrusage(
    resource.RUSAGE_SELF).ru_maxrss / 1024, "success": docked, "torch": "torch" in sys.modules}))
"""


def bench_onnx(n: int = 2000, repeats: int = 3, root: str | None = None) -> dict[str, Any]:
    """The shipped setpoint agent on the first ``n`` cases of the ``hard`` suite: its ONNX
    graph fused in Rust (``eval --model AGENT.onnx``), its SB3 zip through PyTorch (``eval
    --model AGENT.zip``, the per-step vector runner on one torch thread) and the fused fuzzy
    cascade, each in a fresh process (so its peak RSS is its own), alternating, medians of
    ``repeats``. Empty when the agent's files or the sb3 extra are missing (the PyTorch row is
    then absent: NaN ratios)."""
    import importlib.util
    import json
    import subprocess
    from pathlib import Path

    base = Path(root) if root else Path.cwd()
    onnx_file, zip_file = base / f"{ONNX_AGENT}.onnx", base / f"{ONNX_AGENT}.zip"
    if not onnx_file.is_file():
        return {}
    rows = {"onnx": ("model", str(onnx_file)), "cascade": ("policy", "fuzzy")}
    if zip_file.is_file() and importlib.util.find_spec("stable_baselines3") is not None:
        rows["pytorch"] = ("model", str(zip_file))
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in rows}
    for _ in range(repeats):
        for k, (kind, spec) in rows.items():
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", _RSS_CODE, kind, spec, str(n)],
                capture_output=True, text=True,
            )  # fmt: skip
            wall = time.perf_counter() - t0
            if out.returncode != 0:
                raise RuntimeError(f"bench onnx {k}: {out.stderr.strip()[-500:]}")
            runs[k].append({**json.loads(out.stdout.strip().splitlines()[-1]), "wall": wall})
    res: dict[str, Any] = {"cases": n, "agent": ONNX_AGENT}
    for k, rs in runs.items():
        res[k] = {
            "seconds": statistics.median(r["seconds"] for r in rs),
            "process seconds": statistics.median(r["wall"] for r in rs),
            "peak_rss_mb": max(r["peak_rss_mb"] for r in rs),
            "success": rs[0]["success"],
            "imports torch": rs[0]["torch"],
        }
    sec = {k: res[k]["seconds"] for k in rows}
    wall = {k: res[k]["process seconds"] for k in rows}
    # The command as a user or a CI job runs it (start, imports, load, episodes, exit) ...
    res["onnx vs pytorch"] = _ratio(wall.get("pytorch"), wall["onnx"])
    # ... and the episodes alone (run_episodes, after the imports and the load).
    res["onnx vs pytorch, episodes"] = _ratio(sec.get("pytorch"), sec["onnx"])
    res["onnx / cascade time"] = _ratio(sec["onnx"], sec["cascade"])
    return res


def onnx_targets(o: dict[str, Any]) -> list[dict[str, Any]]:
    """The ONNX row's targets: >= 20x PyTorch (the whole command, and the episodes alone),
    within 3x of the cascade's episodes (3 x cascade time / ONNX time >= 1), peak RSS under
    150 MB (150 / peak >= 1)."""
    if not o:
        return []
    rows = [
        ("ONNX vs --model ZIP, whole command", o["onnx vs pytorch"], 20.0),
        ("ONNX vs --model ZIP, episodes alone", o["onnx vs pytorch, episodes"], 20.0),
        ("ONNX fused within 3x of the cascade", _ratio(3.0, o["onnx / cascade time"]), 1.0),
        ("ONNX peak RSS vs 150 MB", _ratio(150.0, o["onnx"]["peak_rss_mb"]), 1.0),
    ]
    return [
        {"target": name, "ratio": ratio, "needed": need, "met": bool(ratio >= need)}
        for name, ratio, need in rows
    ]


def report_onnx(o: dict[str, Any] | None, check: bool = False) -> list[str]:
    """The ONNX section of the report: the figures, and with ``check`` its targets' marks
    and ratios (as ``report``'s targets)."""
    if not o:
        return ["", "(e) ONNX agent: not available (no baselines/models/*.onnx here)"]
    lines = [
        "",
        f"(e) the shipped setpoint agent ({o['agent']}), {o['cases']} hard cases, each path in "
        "its own process",
        f"  {'path':<28} {'episodes':>8} {'command':>8} {'peak RSS':>9} {'success':>8} "
        "torch imported",
    ]
    names = {"onnx": "ONNX fused (Rust, tract)", "pytorch": "--model ZIP (PyTorch)",
             "cascade": "fuzzy cascade (fused)"}  # fmt: skip
    for k, label in names.items():
        if k in o:
            r = o[k]
            lines.append(
                f"  {label:<28} {r['seconds']:>7.2f}s {r['process seconds']:>7.2f}s "
                f"{r['peak_rss_mb']:>6.0f} MB "
                f"{r['success']:>8.4f} {'yes' if r['imports torch'] else 'no'}"
            )
    if not check:
        ratios = {t["target"]: t["ratio"] for t in onnx_targets(o)}
        lines += [f"  {name}: {ratio:.2f}x" for name, ratio in ratios.items()]
        return lines
    for t in onnx_targets(o):
        mark = "ok  " if t["met"] else "MISS"
        lines.append(f"  {mark} {t['target']:<38} {t['ratio']:>7.2f}x (needs >= {t['needed']}x)")
    return lines
