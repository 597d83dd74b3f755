"""ONNX fidelity of the shipped agents: for every agent in baselines/models/ (results.json's
``shipped``) and the reported suites (grid, random-2000, random strict, hard-2000), the
success rate by both paths, the ONNX graph run fused in Rust (``eval --model AGENT.onnx``)
and the SB3 zip through PyTorch (``eval --model AGENT.zip``), the share of cases with the same
outcome, and each disagreement: its case, both outcomes and steps, and the step where the two
paths' actions first differ and by how much (float32 reduction order: tract's and PyTorch's
matrix products sum in different orders, so an action may differ in its last bits, which near
a decision boundary changes the episode).

Targets: success within 0.2 points and at least 99.5% same outcome per agent and suite.

    python baselines/onnx_fidelity.py [--json OUT.json] [--agents KEY ...]

Needs the sb3 extra (the PyTorch path). Prints a Markdown table; exit 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from truck_env import OnnxPolicy, TruckTrailerEnv
from truck_env.benchmark import make_suite, run_episodes
from truck_env.benchmark.models import load_sb3, one_torch_thread
from truck_env.benchmark.resolve import load_onnx

ROOT = Path(__file__).resolve().parents[1]
SUITES = (
    ("grid", "grid", 0, "standard"),
    ("random", "random", 2000, "standard"),
    ("random strict", "random", 2000, "strict"),
    ("hard", "hard", 2000, "standard"),
)
MAX_GAP_POINTS = 0.2
MIN_AGREEMENT = 0.995


def first_difference(model, onnx: OnnxPolicy, case, mode, dynamics, tolerance):
    """Steps both policies side by side along the PyTorch path's episode from ``case``:
    the first step whose actions differ, and by how much (None if none do)."""
    env = TruckTrailerEnv(action_mode=mode, dynamics=dynamics, tolerance=tolerance)
    obs, _ = env.reset(options={"state": [float(v) for v in case]})
    for t in range(1000):
        with one_torch_thread():
            a = model.predict(obs[None], deterministic=True)[0]
        b = onnx.predict(obs[None])[0]
        if not np.array_equal(a, b):
            return t, float(np.max(np.abs(a.astype(np.float64) - b)))
        obs, _, term, trunc, _ = env.step(a[0])
        if term or trunc:
            return None
    return None


def compare(key: str, info: dict) -> list[dict]:
    zip_path = ROOT / info["path"]
    onnx_path = zip_path.with_suffix(".onnx")
    torch_pol = load_sb3(str(zip_path), info["algo"], info["mode"])
    onnx_pol = load_onnx(str(onnx_path), info["mode"])
    model = torch_pol.act.__closure__[0].cell_contents  # the SB3 model sb3_policy wraps
    rows = []
    for name, suite, n, tolerance in SUITES:
        cases = make_suite(suite, episodes=n or 1000, seed=0).cases
        kw = dict(dynamics=info["dynamics"], tolerance=tolerance, progress=False)
        a, _ = run_episodes(torch_pol, cases, **kw)
        b, _ = run_episodes(onnx_pol, cases, **kw)
        ok_a = np.array([r["outcome"] == "docked" for r in a])
        ok_b = np.array([r["outcome"] == "docked" for r in b])
        same = np.array([x["outcome"] == y["outcome"] for x, y in zip(a, b, strict=True)])
        diffs = []
        for i in np.flatnonzero(~same):
            where = first_difference(
                model, onnx_pol.rust, cases[i], info["mode"], info["dynamics"], tolerance
            )
            diffs.append({
                "case": [float(v) for v in cases[i]],
                "torch": [a[i]["outcome"], a[i]["steps"]],
                "onnx": [b[i]["outcome"], b[i]["steps"]],
                "first_differing_step": None if where is None else where[0],
                "action_gap": None if where is None else where[1],
            })  # fmt: skip
        rows.append({
            "agent": key, "suite": name, "cases": len(cases),
            "torch": float(ok_a.mean()), "onnx": float(ok_b.mean()),
            "agreement": float(same.mean()), "disagreements": diffs,
        })  # fmt: skip
        print(
            f"{key} / {name}: torch {ok_a.mean():.4f} onnx {ok_b.mean():.4f} "
            f"same {same.mean():.4f} ({len(diffs)} differ)",
            file=sys.stderr,
        )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="write the rows (with every disagreement) as JSON")
    ap.add_argument("--agents", nargs="*", help="results.json keys (default: all shipped)")
    args = ap.parse_args(argv)
    shipped = json.loads((ROOT / "baselines/results/results.json").read_text())["shipped"]
    keys = args.agents or sorted(shipped)
    rows = [r for k in keys for r in compare(k, shipped[k])]
    print("| agent | suite | cases | PyTorch | ONNX | gap (points) | same outcome | differ |")
    print("|---|---|---|---|---|---|---|---|")
    ok = True
    for r in rows:
        gap = 100 * abs(r["onnx"] - r["torch"])
        hit = gap <= MAX_GAP_POINTS and r["agreement"] >= MIN_AGREEMENT
        ok &= hit
        print(
            f"| {r['agent']} | {r['suite']} | {r['cases']} | {r['torch']:.4f} | {r['onnx']:.4f} "
            f"| {gap:.2f} | {100 * r['agreement']:.2f}% | {len(r['disagreements'])}"
            f"{'' if hit else ' (target missed)'} |"
        )
    for r in rows:
        for d in r["disagreements"]:
            step = d["first_differing_step"]
            why = (
                f"actions first differ at step {step} by {d['action_gap']:.2g}"
                if step is not None
                else "no action differs along the PyTorch episode"
            )
            print(
                f"- {r['agent']} / {r['suite']}: case {np.round(d['case'], 3).tolist()}: "
                f"PyTorch {d['torch'][0]} in {d['torch'][1]}, ONNX {d['onnx'][0]} in "
                f"{d['onnx'][1]}; {why}"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
