"""Trains every configuration with 5 seeds, evaluates every final model, the fuzzy baselines
and the ceiling of each mode (the shipped feasibility labels) on the same suites, and writes
``baselines/results/RESULTS.md``, ``results.json`` and ``learning_curves.png``; ships one agent
per (mode, dynamics) (setpoint paper, setpoint kinematic, steer paper, residual paper), chosen
on a validation suite, to
``baselines/models/``.

    python baselines/run_results.py                      # every config x seeds 0-4, resumable
    python baselines/run_results.py --jobs 2             # two training processes at a time
    python baselines/run_results.py --configs sac_setpoint_paper --seeds 0 1
    python baselines/run_results.py --report-only        # the report from the finished runs
    python baselines/run_results.py --timesteps 20000 --runs /tmp/quick --no-ship  # a look

Resumable: each finished (config, seed) run is stored in ``baselines/results/runs/<config>-
s<seed>/`` (``run.json``: its metrics on every reported and validation suite, the learning
curve, wall time, machine; ``model.zip``, git-ignored except where shipped), and a rerun skips
the finished ones and trains the missing ones. A run whose config changed since it was stored
(another config digest) is trained again. Delete a run's directory to redo it.

Every number in RESULTS.md comes from this script, the committed configs and the stored runs.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from truck_env.benchmark import (
    Policy,
    compare,
    evaluate,
    load_sb3,
    make_suite,
    resolve_policies,
)
from truck_env.benchmark import labels as labels_mod
from truck_env.benchmark.robust import PERTURBATIONS, robustness
from truck_env.reporting import machine
from truck_env.training.schema import load_config, suite_labels

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
RUNS = RESULTS / "runs"
SEEDS = (0, 1, 2, 3, 4)
#: (label, suite name, episodes, seed, tolerance): the reported suites.
SUITES = [
    ("grid", "grid", 0, 0, "standard"),
    ("random", "random", 2000, 0, "standard"),
    ("random strict", "random", 2000, 0, "strict"),
    ("hard", "hard", 2000, 0, "standard"),
]
#: The validation suites the shipped agents are chosen on: seed 777, disjoint from every
#: reported suite (seed 0) and from the training-time evaluation (seed 12345).
VALIDATION = [
    ("val hard", "hard", 1000, 777, "standard"),
    ("val random strict", "random", 1000, 777, "strict"),
]
#: (mode, dynamics) that get a shipped agent; any algorithm may win.
SHIP = (("setpoint", "paper"), ("setpoint", "kinematic"), ("steer", "paper"), ("residual", "paper"))
#: Configs named ``*_scratch``: recipes trained from scratch (no planner, no demonstrations, no
#: transfer) that are kept out of ``SHIP``'s choice (the shipped agents stay what they are) and
#: ship on their own as ``<algo>_<mode>_<dynamics>_scratch.zip``, if a run of theirs has the
#: best validation score of every from-scratch run of that mode and dynamics.
SCRATCH = "_scratch"
#: The from-scratch targets per (mode, dynamics, algorithms): the 5-seed mean on `hard` at least
#: ``hard`` (setpoint: the ceiling minus 0.02), every seed at least 0.99 on `random` strict, sd
#: on `hard` at most 0.02.
SCRATCH_TARGETS = (
    ("setpoint", "paper", ("PPO", "SAC", "TD3"), "ceiling"),
    ("setpoint", "kinematic", ("PPO", "SAC", "TD3"), "ceiling"),
    ("steer", "paper", ("PPO", "SAC"), 0.95),
)
BASELINES = ("fuzzy", "fuzzy-tuned", "flc-t")
#: The action mode whose labels bound a mode (residual steers through FLC_C like setpoint).
LABEL_MODE = {"setpoint": "setpoint", "residual": "setpoint", "steer": "steer"}


def _suite(name: str, episodes: int, seed: int):
    return make_suite(name, episodes=episodes or 1000, seed=seed)


def _evaluate(policy: Policy, dynamics: str, suites=SUITES) -> dict[str, dict]:
    out = {}
    for label, name, episodes, seed, tol in suites:
        rep = evaluate([policy], _suite(name, episodes, seed), dynamics=(dynamics,),
                       tolerance=tol, progress=False)  # fmt: skip
        m = dict(rep["policies"][0]["metrics"])
        out[label] = m
    return out


def _results(policies: list[Policy], dynamics: str, suite_row) -> dict[str, dict]:
    label, name, episodes, seed, tol = suite_row
    rep = evaluate(policies, _suite(name, episodes, seed), dynamics=(dynamics,), tolerance=tol,
                   progress=False)  # fmt: skip
    return {r["name"]: r for r in rep["policies"]}


def ceiling(suite_row, dynamics: str, mode: str) -> dict | None:
    """The mode's ceiling on a reported suite: the fraction of certified-dockable cases in the
    shipped labels (``truck_env/labels/``), and their case indices; ``None`` without labels."""
    label, name, episodes, seed, tol = suite_row
    suite = _suite(name, episodes, seed)
    want = LABEL_MODE.get(mode, mode)
    for path, d in labels_mod.shipped(suite):
        t = d["task"]
        if t["dynamics"] == dynamics and t["mode"] == want and t["tolerance"] == tol:
            dock = sorted(c["case"] for c in d["cases"] if c["label"] == "dockable")
            return {"rate": len(dock) / d["suite"]["n"], "dockable": dock,
                    "n": d["suite"]["n"], "file": path.name}  # fmt: skip
    return None


def config_digest(cfg: dict) -> str:
    keep = {k: cfg[k] for k in ("algo", "total_timesteps", "env", "hyperparams", "eval")}
    if "init" in cfg:  # the bytes of the model a run starts from (reshipped: trained again)
        keep["init"] = hashlib.sha256(Path(cfg["init"]).read_bytes()).hexdigest()
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def _digests(cfg: dict) -> set[str]:
    """The config's digest, and the one runs stored before SB3's SAC stopped writing
    ``use_sde = False`` into the config's ``policy_kwargs`` (train now passes a copy)."""
    out = {config_digest(cfg)}
    if cfg["algo"] == "SAC":
        c = copy.deepcopy(cfg)
        c["hyperparams"].setdefault("policy_kwargs", {})["use_sde"] = False
        out.add(config_digest(c))
    return out


def _slim(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not isinstance(v, list | dict) or k in
            ("success_ci95", "outcome_counts")}  # fmt: skip


def run_one(name: str, seed: int, runs: str, timesteps: int | None, scratch: str) -> dict:
    """Trains one (config, seed), evaluates its final model on the reported and validation
    suites, stores ``run.json`` and ``model.zip`` in ``<runs>/<name>-s<seed>/``."""
    import torch

    from truck_env.training.sb3_train import train

    torch.set_num_threads(1)
    cfg = load_config(HERE / "configs" / f"{name}.toml")
    digest = config_digest(cfg)
    dest = Path(runs) / f"{name}-s{seed}"
    t0 = time.perf_counter()
    s = train(cfg, seed=seed, total_timesteps=timesteps, out=Path(scratch) / f"{name}-s{seed}")
    env = cfg["env"]
    dyn, mode = env.get("dynamics", "paper"), env["action_mode"]
    # The run's agent: the best of its periodic evaluations on the training-time suites
    # (seed 12345, disjoint from the reported and validation suites), else the final model.
    best = Path(s["model"]).with_name("best_model.zip")
    model = best if best.is_file() else Path(s["model"])
    policy = load_sb3(str(model), cfg["algo"], mode)
    policy.name = name
    metrics = {k: _slim(v) for k, v in _evaluate(policy, dyn, SUITES + VALIDATION).items()}
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, dest / "model.zip")
    run = {
        "config": name, "algo": cfg["algo"], "mode": mode, "dynamics": dyn, "seed": seed,
        "config_digest": digest, "env": env, "hyperparams": cfg["hyperparams"],
        "timesteps": s["total_timesteps"], "train_wall_s": s["wall_s"], "agent": model.name,
        "agent_timesteps": _best_step(s["evaluations"]) if model == best else s["total_timesteps"],
        "wall_s": round(time.perf_counter() - t0, 1), "machine": machine(),
        "evaluations": s["evaluations"], "fuzzy_train_eval": s.get("fuzzy_all") or s["fuzzy"],
        "metrics": metrics,
    }  # fmt: skip
    tmp = dest / "run.json.tmp"
    tmp.write_text(json.dumps(run, indent=1, default=str))
    os.replace(tmp, dest / "run.json")  # a run counts as finished only once this exists
    return run


def _best_step(rows: list[dict]) -> int | None:
    """The timesteps of the first evaluation with the best mean over the eval suites (the
    one ``best_model.zip`` was saved at)."""
    if not rows:
        return None

    def score(e):
        per = [v for k, v in e.items() if k.startswith("success ")]
        return float(np.mean(per)) if per else e["success_rate"]

    best = max(score(e) for e in rows)
    return next(e["timesteps"] for e in rows if score(e) == best)


def _at(step: int | None) -> str:
    """The ``agent at`` cell: the step of the run's agent, ``0 (start)`` for a fine-tune that
    kept the model it started from, ``-`` if unknown."""
    return "-" if step is None else "0 (start)" if step == 0 else f"{step:,}"


def _stored(runs: Path, name: str, seed: int, digest: set[str] | None) -> dict | None:
    p = runs / f"{name}-s{seed}" / "run.json"
    if not p.is_file():
        return None
    r = json.loads(p.read_text())
    if digest is not None and r.get("config_digest") not in digest:
        return None
    return r


def _fmt_rate(m: dict) -> str:
    return f"{m['success_rate']:.3f}"


def _mean_sd(xs: list[float]) -> str:
    if len(xs) == 1:
        return f"{xs[0]:.3f}"
    return f"{np.mean(xs):.3f} +- {np.std(xs, ddof=1):.3f}"


def _plot(runs: list[dict], ceilings: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[dict]] = {}
    for r in runs:
        groups.setdefault(r["config"], []).append(r)
    n = len(groups)
    if not n:
        return
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows), squeeze=False)
    colors = ("tab:red", "tab:blue", "tab:green")
    for ax, (name, rs) in zip(axes.flat, sorted(groups.items()), strict=False):
        labels = [k[len("success ") :] for k in rs[0]["evaluations"][0] if k.startswith("success ")]
        labels = labels or ["eval"]
        for j, lab in enumerate(labels):
            key = f"success {lab}" if lab != "eval" else "success_rate"
            curves = [
                ([e["timesteps"] for e in r["evaluations"]], [e[key] for e in r["evaluations"]])
                for r in rs
                if r["evaluations"]
            ]
            for x, y in curves:
                ax.plot(x, y, color=colors[j % 3], lw=0.7, alpha=0.45)
            m = min(len(c[1]) for c in curves)
            ys = np.array([c[1][:m] for c in curves])
            ax.plot(curves[0][0][:m], ys.mean(0), color=colors[j % 3], lw=2,
                    label=f"{lab} (12345), mean of {len(curves)}")  # fmt: skip
            ce = ceilings.get((rs[0]["dynamics"], rs[0]["mode"], lab))
            if ce is not None:
                ax.axhline(ce, color=colors[j % 3], ls=":", lw=1.2,
                           label=f"{lab} ceiling (labels, seed 0): {ce:.3f}")  # fmt: skip
            fz = rs[0]["fuzzy_train_eval"]
            if isinstance(fz, dict) and lab in fz:
                ax.axhline(fz[lab], color=colors[j % 3], ls="--", lw=0.8, alpha=0.7,
                           label=f"{lab}: fuzzy cascade {fz[lab]:.3f}")  # fmt: skip
        ax.set_title(f"{name} ({len(rs)} seeds)", fontsize=9)
        ax.set_xlabel("timesteps")
        ax.ticklabel_format(style="sci", axis="x", scilimits=(0, 0))
        ax.set_ylabel("success (500 seeded cases)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="lower right")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _val_score(r: dict) -> float:
    return float(np.mean([r["metrics"][v[0]]["success_rate"] for v in VALIDATION]))


def _ship(runs: list[dict], runs_dir: Path, previous: dict) -> dict:
    """Per (mode, dynamics) in ``SHIP``: the run with the best mean over the validation suites
    (seed 777), copied to ``baselines/models/<algo>_<mode>_<dynamics>.zip``."""
    models = HERE / "models"
    models.mkdir(exist_ok=True)
    shipped = {}
    for mode, dyn in SHIP:
        cands = [r for r in runs if r["mode"] == mode and r["dynamics"] == dyn
                 and not r["config"].endswith(SCRATCH)]  # fmt: skip
        if not cands:
            if f"{mode} {dyn}" in previous:
                shipped[f"{mode} {dyn}"] = previous[f"{mode} {dyn}"]
            continue
        best = max(cands, key=lambda r: (_val_score(r), -r["seed"]))
        src = runs_dir / f"{best['config']}-s{best['seed']}" / "model.zip"
        dest = models / f"{best['algo'].lower()}_{mode}_{dyn}.zip"
        if src.is_file():
            for old in models.glob(f"*_{mode}_{dyn}.zip"):
                if old != dest:
                    old.unlink()
            shutil.copyfile(src, dest)
        else:
            # The best run's model is not here (a fresh clone keeps only the shipped zips): the
            # shipped file stays what it was, and so does the record of which run it is.
            if dest.is_file() and f"{mode} {dyn}" in previous:
                shipped[f"{mode} {dyn}"] = previous[f"{mode} {dyn}"]
            print(f"warning: {src} missing (a fresh clone?); {mode} {dyn} not reshipped")
            continue
        shipped[f"{mode} {dyn}"] = {
            "config": best["config"], "algo": best["algo"], "seed": best["seed"],
            "mode": mode, "dynamics": dyn, "path": str(dest.relative_to(HERE.parent)),
            "validation": {v[0]: best["metrics"][v[0]]["success_rate"] for v in VALIDATION},
        }  # fmt: skip
    return shipped


def _is_scratch(name: str) -> bool:
    """A config trained from scratch: an SB3 algorithm, no ``init`` (DAgger distils the planner,
    a fine-tune starts from another agent)."""
    cfg = load_config(HERE / "configs" / f"{name}.toml")
    return cfg["algo"] in ("PPO", "SAC", "TD3") and "init" not in cfg


def _ship_scratch(runs: list[dict], runs_dir: Path, previous: dict) -> dict:
    """Per (mode, dynamics) of a ``*_scratch`` config: the from-scratch run with the best mean
    over the validation suites; copied to ``baselines/models/<algo>_<mode>_<dynamics>_scratch
    .zip`` only if it is a ``*_scratch`` config's (else the record names the run that stays the
    best from scratch, and nothing is shipped)."""
    models = HERE / "models"
    out = {}
    keys = sorted({(r["mode"], r["dynamics"]) for r in runs if r["config"].endswith(SCRATCH)})
    for mode, dyn in keys:
        cands = [r for r in runs if r["mode"] == mode and r["dynamics"] == dyn
                 and _is_scratch(r["config"])]  # fmt: skip
        best = max(cands, key=lambda r: (_val_score(r), -r["seed"]))
        rec = {
            "config": best["config"], "algo": best["algo"], "seed": best["seed"], "mode": mode,
            "dynamics": dyn,
            "validation": {v[0]: best["metrics"][v[0]]["success_rate"] for v in VALIDATION},
        }  # fmt: skip
        key = f"{mode} {dyn}"
        if not best["config"].endswith(SCRATCH):
            out[key] = dict(rec, path=None)
            continue
        src = runs_dir / f"{best['config']}-s{best['seed']}" / "model.zip"
        dest = models / f"{best['algo'].lower()}_{mode}_{dyn}{SCRATCH}.zip"
        if not src.is_file():  # a fresh clone: the shipped file and its record stay
            if key in previous:
                out[key] = previous[key]
            print(f"warning: {src} missing (a fresh clone?); {key} from scratch not reshipped")
            continue
        for old in models.glob(f"*_{mode}_{dyn}{SCRATCH}.zip"):
            if old != dest:  # a superseded agent goes with its ONNX file
                old.unlink()
                old.with_suffix(".onnx").unlink(missing_ok=True)
        shutil.copyfile(src, dest)
        out[key] = dict(rec, path=str(dest.relative_to(HERE.parent)))
    return out


def _scratch_lines(runs: list[dict], scratch: dict, ceil: dict) -> list[str]:
    """The from-scratch section: what ships, then the from-scratch targets per config
    of the targeted (algorithm, mode, dynamics), each met or missed with its figures."""

    def ok(b: bool) -> str:
        return "met" if b else "missed"

    lines = []
    for k, v in scratch.items():
        val = ", ".join(f"{a} {b:.3f}" for a, b in v["validation"].items())
        if v.get("path"):
            lines.append(f"- {k}: `{v['path']}` = `{v['config']}` seed {v['seed']} "
                         f"(validation: {val})")  # fmt: skip
        else:
            lines.append(f"- {k}: nothing shipped; the best from-scratch run on validation is "
                         f"still `{v['config']}` seed {v['seed']} ({val})")  # fmt: skip
    lines += ["", "Targets (from scratch, over 5 seeds: every seed at least 0.99 on `random` "
              "strict, the mean on `hard` at least the bar (setpoint: the ceiling - 0.02), sd "
              "on `hard` at most 0.02):", ""]  # fmt: skip
    for mode, dyn, algos, bar in SCRATCH_TARGETS:
        bar_v = (ceil.get((dyn, mode, "hard")) or 0) - 0.02 if bar == "ceiling" else bar
        for algo in algos:
            names = sorted({r["config"] for r in runs if r["algo"] == algo and r["mode"] == mode
                            and r["dynamics"] == dyn and _is_scratch(r["config"])})  # fmt: skip
            if not names:
                lines.append(f"- {algo} {mode} {dyn}: no from-scratch config (missed)")
            for name in names:
                rs = sorted((r for r in runs if r["config"] == name), key=lambda r: r["seed"])
                strict = [r["metrics"]["random strict"]["success_rate"] for r in rs]
                hard = [r["metrics"]["hard"]["success_rate"] for r in rs]
                sd = float(np.std(hard, ddof=1)) if len(hard) > 1 else float("nan")
                lines.append(
                    f"- {algo} {mode} {dyn}, `{name}` ({len(rs)} seeds"
                    + ("" if len(rs) >= 5 else ", fewer than 5: missed")
                    + f"): `random` strict per seed {', '.join(f'{x:.3f}' for x in strict)} "
                    f"(min {min(strict):.3f}: {ok(min(strict) >= 0.99)}); `hard` mean "
                    f"{np.mean(hard):.3f} against {bar_v:.3f} ({ok(np.mean(hard) >= bar_v)}); "
                    f"sd {sd:.3f} ({ok(sd <= 0.02)})"
                )
    return lines


def _compare_shipped(info: dict) -> list[dict]:
    """A shipped agent against the fuzzy cascades and the planner's certified sequences
    (the labels), paired on every reported suite's cases (McNemar's exact test)."""
    dyn, mode = info["dynamics"], info["mode"]
    agent = load_sb3(str(HERE.parent / info["path"]), info["algo"], mode)
    agent.name = Path(info["path"]).stem
    rows = []
    bases = ["fuzzy", "fuzzy-tuned"] + (["flc-t"] if mode == "residual" else [])
    for row in SUITES:
        pols = resolve_policies(bases) + [agent]
        res = _results(pols, dyn, row)
        ag = res[agent.name]
        ce = ceiling(row, dyn, mode)
        if ce is not None:  # the planner's certified-dockable cases as a paired "policy"
            dock = set(ce["dockable"])
            res["planner (labels)"] = {
                "name": "planner (labels)", "dynamics": dyn,
                "episodes": [dict(e, outcome="docked" if e["case"] in dock else "other")
                             for e in ag["episodes"]],
                "metrics": {"success_rate": ce["rate"]},
            }  # fmt: skip
        for base in bases + (["planner (labels)"] if ce is not None else []):
            c = compare(res[base], ag)
            rows.append({
                "suite": row[0], "baseline": base, "agent": agent.name,
                "baseline_rate": res[base]["metrics"]["success_rate"],
                "agent_rate": ag["metrics"]["success_rate"],
                "success_diff": c["success_diff"], "mcnemar": c["mcnemar"],
                "significant": c["significant"],
            })  # fmt: skip
    return rows


#: The suite of the robustness section: the reported `hard` suite.
ROBUST_SUITE = ("hard", "hard", 2000, 0, "standard")


def _robustness(shipped: dict) -> list[dict]:
    """Per dynamics of a shipped agent: the fuzzy cascade and that dynamics' shipped agents on
    the reported `hard` suite, nominal and under every robustness perturbation (paired with
    the same policy's nominal run); one row per policy."""
    rows = []
    label, name, episodes, seed, tol = ROBUST_SUITE
    suite = _suite(name, episodes, seed)
    for dyn in sorted({v["dynamics"] for v in shipped.values()}):
        pols = resolve_policies(["fuzzy"])
        for v in shipped.values():
            if v["dynamics"] == dyn:
                agent = load_sb3(str(HERE.parent / v["path"]), v["algo"], v["mode"])
                agent.name = Path(v["path"]).stem
                pols.append(agent)
        task = {"dynamics": (dyn,), "tolerance": tol, "progress": False}
        nominal = evaluate(pols, suite, **task)
        block = robustness(nominal, pols, suite, evaluate=evaluate, **task)
        by = {(e["policy"], e["perturbation"]): e for e in block["results"]}
        for r in nominal["policies"]:
            rows.append({
                "policy": r["name"], "mode": r["mode"], "dynamics": dyn,
                "nominal": r["metrics"]["success_rate"],
                "perturbed": {p.name: {k: by[(r["name"], p.name)][k] for k in
                                       ("success_rate", "change", "mcnemar", "significant")}
                              for p in PERTURBATIONS},
            })  # fmt: skip
    return rows


def _targets(runs: list[dict], shipped: dict, comparisons: dict, ceil: dict) -> list[str]:
    """The baselines' targets, each with its figure and met / not met."""

    def ok(b: bool) -> str:
        return "met" if b else "not met"

    def mean(rs: list[dict], suite: str) -> float:
        return float(np.mean([r["metrics"][suite]["success_rate"] for r in rs]))

    lines = []
    gaps = []  # per config: the gap between its mean on hard and its mode's ceiling
    for name in sorted({r["config"] for r in runs}):
        rs = [r for r in runs if r["config"] == name]
        if rs[0]["algo"] in ("SAC", "TD3") and rs[0]["mode"] == "setpoint":
            m = mean(rs, "random")
            lines.append(f"- `{name}` mean `random` over {len(rs)} seeds >= 0.99: {m:.3f} "
                         f"({ok(m >= 0.99)})")  # fmt: skip
        ce = ceil.get((rs[0]["dynamics"], rs[0]["mode"], "hard"))
        if ce is not None:
            m = mean(rs, "hard")
            gaps.append((ce - m, name, m, ce, len(rs)))
    if gaps:
        gap, name, m, ce, n = min(gaps)
        lines.append(f"- best config's mean `hard` over {n} seeds within 0.03 of its mode's "
                     f"ceiling: `{name}` {m:.3f} against {ce:.3f} ({gap:.3f} below): "
                     f"{ok(gap <= 0.03)}")  # fmt: skip
    metrics = {}
    for k, v in shipped.items():
        r = next((r for r in runs if r["config"] == v["config"] and r["seed"] == v["seed"]), None)
        if r is None:
            continue
        m = metrics[k] = r["metrics"]
        hard, strict = m["hard"]["success_rate"], m["random strict"]["success_rate"]
        full = all(m[s]["success_rate"] == 1.0 for s in ("grid", "random"))
        ce = ceil.get((v["dynamics"], v["mode"], "hard"))
        if v["mode"] == "setpoint" and ce is not None:
            lines.append(
                f"- shipped {k}: `hard` {hard:.3f} within 0.015 of the ceiling "
                f"{ce:.3f}: {ok(hard >= ce - 0.015)}; `random` strict {strict:.3f} >= 0.99: "
                f"{ok(strict >= 0.99)}; grid and `random` 1.000: {ok(full)}"
            )
        elif v["mode"] == "steer":
            lines.append(f"- shipped {k}: `hard` {hard:.3f} >= 0.98: {ok(hard >= 0.98)}; "
                         f"`random` strict {strict:.3f} >= 0.99: {ok(strict >= 0.99)}")  # fmt: skip
    if "setpoint paper" in metrics and "setpoint kinematic" in metrics:
        p, k = metrics["setpoint paper"], metrics["setpoint kinematic"]
        d = {s: k[s]["success_rate"] - p[s]["success_rate"] for s in ("hard", "random strict")}
        lines.append("- shipped setpoint kinematic within 0.02 of the paper agent: "
                     + ", ".join(f"`{s}` {v:+.3f}" for s, v in d.items())
                     + f": {ok(all(v >= -0.02 for v in d.values()))}")  # fmt: skip
    ce = ceil.get(("kinematic", "setpoint", "hard"))
    if "setpoint kinematic" in metrics and ce is not None:
        # The other reading of "the kinematic model within 0.02 of those": of the setpoint
        # targets themselves (hard within 0.035 of its own ceiling, strict >= 0.97, ...).
        # Four decimals: on 2000 cases a rate is a multiple of 0.0005, and the bar is
        # inclusive ("within"), up to rounding (1e-9).
        k = {s: metrics["setpoint kinematic"][s]["success_rate"] for s, *_ in SUITES}
        lines.append(
            f"- shipped setpoint kinematic within 0.02 of the setpoint targets: `hard` "
            f"{k['hard']:.4f} >= {ce - 0.035:.4f} (its ceiling {ce:.4f} - 0.015 - 0.02): "
            f"{ok(k['hard'] >= ce - 0.035 - 1e-9)}; `random` strict {k['random strict']:.3f} >= "
            f"0.97: {ok(k['random strict'] >= 0.97)}; grid and `random` >= 0.98: "
            f"{ok(min(k['grid'], k['random']) >= 0.98)}"
        )
    rows = [c for c in comparisons.get("residual paper", []) if c["baseline"] == "flc-t"]
    if rows:
        below = [c["suite"] for c in rows if c["success_diff"] < 0 and c["significant"]]
        hard = next(c for c in rows if c["suite"] == "hard")
        lines.append(
            "- shipped residual agent never significantly below FLC_T on a reported suite: "
            + (f"below on {', '.join(below)}" if below else "never below")
            + f" ({ok(not below)}); above it on `hard`: {hard['agent_rate']:.3f} against "
            f"{hard['baseline_rate']:.3f}, p = {hard['mcnemar']['p']:.3g} "
            f"({ok(hard['success_diff'] > 0 and hard['significant'])})"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--configs", nargs="*", help="config names (default: all SB3 configs)")
    p.add_argument("--seeds", nargs="*", type=int, default=list(SEEDS))
    p.add_argument("--jobs", type=int, default=1, help="training processes at a time")
    p.add_argument("--timesteps", type=int, help="override every config's budget")
    p.add_argument("--runs", default=str(RUNS), help="where finished runs are stored")
    p.add_argument("--scratch", default="runs/results", help="training run directories")
    p.add_argument("--out", default=str(RESULTS))
    p.add_argument("--no-ship", action="store_true", help="do not copy models to baselines/models")
    p.add_argument("--report-only", action="store_true", help="train nothing; report the stored")
    p.add_argument("--no-report", action="store_true", help="train only")
    args = p.parse_args(argv)

    all_names = sorted(
        c.stem for c in (HERE / "configs").glob("*.toml")
        if load_config(c).get("backend", "sb3") != "rllib"
    )  # fmt: skip
    names = args.configs or all_names
    runs_dir = Path(args.runs)
    runs_dir.mkdir(parents=True, exist_ok=True)
    digests = {n: _digests(load_config(HERE / "configs" / f"{n}.toml")) for n in all_names}
    todo = [(n, s) for s in args.seeds for n in names  # seed 0 of every config first
            if _stored(runs_dir, n, s, None if args.timesteps else digests[n]) is None]  # fmt: skip
    if args.report_only:
        todo = []
    print(f"{len(todo)} runs to train: " + ", ".join(f"{n} s{s}" for n, s in todo), flush=True)
    if todo:
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futs = {pool.submit(run_one, n, s, str(runs_dir), args.timesteps, args.scratch):
                    (n, s) for n, s in todo}  # fmt: skip
            for f in as_completed(futs):
                n, s = futs[f]
                try:
                    r = f.result()
                except Exception as e:  # noqa: BLE001 - one failed run must not stop the table
                    print(f"== {n} seed {s}: FAILED: {type(e).__name__}: {e}", flush=True)
                    continue
                print(f"== {n} seed {s}: {r['wall_s']:.0f} s; "
                      + ", ".join(f"{k} {_fmt_rate(m)}" for k, m in r["metrics"].items()),
                      flush=True)  # fmt: skip
    if args.no_report:
        return 0
    runs = [r for n in all_names for s in SEEDS
            if (r := _stored(runs_dir, n, s, None if args.timesteps else digests[n]))]  # fmt: skip
    return report(runs, Path(args.out), runs_dir, ship=not args.no_ship, all_names=all_names)


def _training(name: str) -> str:
    """A config's training line for RESULTS.md: start box, eval suites, the model it starts
    from."""
    cfg = load_config(HERE / "configs" / f"{name}.toml")
    suites = suite_labels(cfg["eval"])
    init = f", from `{os.path.relpath(cfg['init'], HERE.parent)}`" if "init" in cfg else ""
    return (f"`{name}` {cfg['env'].get('start', 'random (default box)')}, eval "
            f"{' + '.join(suites)}{init}")  # fmt: skip


def report(runs: list[dict], out: Path, runs_dir: Path, *, ship: bool, all_names) -> int:
    out.mkdir(parents=True, exist_ok=True)
    dyns = sorted({r["dynamics"] for r in runs} | {"paper", "kinematic"})
    baselines = {}
    for dyn in dyns:
        for name in BASELINES:
            ms = _evaluate(resolve_policies([name])[0], dyn)
            baselines[(name, dyn)] = {k: _slim(v) for k, v in ms.items()}
    ceil = {}
    for dyn in dyns:
        for mode in ("setpoint", "steer"):
            for row in SUITES:
                c = ceiling(row, dyn, mode)
                ceil[(dyn, mode, row[0])] = None if c is None else c["rate"]
    for (dyn, mode, lab), v in list(ceil.items()):
        if mode == "setpoint":
            ceil[(dyn, "residual", lab)] = v
    prev_path = out / "results.json"
    previous = json.loads(prev_path.read_text()).get("shipped", {}) if prev_path.is_file() else {}
    if not isinstance(previous, dict) or any("mode" not in v for v in previous.values()):
        previous = {}
    shipped = _ship(runs, runs_dir, previous) if ship else previous
    prev_scratch = json.loads(prev_path.read_text()).get("shipped_scratch", {}) \
        if prev_path.is_file() else {}  # fmt: skip
    scratch = _ship_scratch(runs, runs_dir, prev_scratch) if ship else prev_scratch
    comparisons = {k: _compare_shipped(v) for k, v in shipped.items()}
    robust = _robustness(shipped) if shipped else []
    _plot(runs, ceil, out / "learning_curves.png")
    mach = machine()
    (out / "results.json").write_text(json.dumps({
        "machine": mach, "suites": SUITES, "validation": VALIDATION,
        "runs": [{k: v for k, v in r.items() if k != "evaluations"} for r in runs],
        "shipped": shipped, "shipped_scratch": scratch, "comparisons": comparisons,
        "robustness": robust,
        "ceilings": {" ".join(k): v for k, v in ceil.items()},
        "baselines": {f"{k[0]} ({k[1]})": v for k, v in baselines.items()},
    }, indent=1, default=str))  # fmt: skip
    total_wall = sum(r["wall_s"] for r in runs)
    missing = [f"{n} s{s}" for n in all_names for s in SEEDS
               if not any(r["config"] == n and r["seed"] == s for r in runs)]  # fmt: skip
    lab = [s[0] for s in SUITES]
    lines = [
        "# Results: RL agents against the fuzzy baseline and the ceiling",
        "",
        f"Machine of this report (the baselines, the ceilings and the shipped agents' "
        f"comparisons and robustness): {mach}; of the stored runs (their tables and wall "
        f"times): {'; '.join(sorted({str(r.get('machine', '?')) for r in runs}))}. "
        "Torch policies' bits can differ between CPUs, so a shipped agent's figure below may "
        "differ from its run's by a case. "
        "Produced by `python baselines/run_results.py` from the configs in "
        "`baselines/configs/` and the finished runs stored in `baselines/results/runs/` "
        f"(resumable). {len(runs)} runs; the sum of their wall times (training, its periodic "
        "evaluations and the final evaluation on the reported and validation suites) is "
        f"{total_wall:.0f} s ({total_wall / 3600:.2f} h of one process; two ran at a time).",
        "",
        "Suites (the same cases for every policy): "
        + "; ".join(
            f"`{lb}` = {n}{f' --episodes {e}' if e else ''} --seed {s} --tolerance {t}"
            for lb, n, e, s, t in SUITES
        )
        + ". Training (start box; the suites of the periodic evaluation, seed 12345, 500 cases "
        "each; the model a fine-tune starts from): "
        + "; ".join(_training(n) for n in sorted({r["config"] for r in runs}))
        + ". A run's agent is its best checkpoint on the mean of its periodic evaluation's "
        "suites (the step in the `agent at` column; a fine-tune's step 0 is its start). The "
        "shipped agents are chosen on the validation suites "
        + "; ".join(
            f"`{lb}` = {n} --episodes {e} --seed {s} --tolerance {t}"
            for lb, n, e, s, t in VALIDATION
        )  # fmt: skip
        + " (mean success), whose seed (777) is disjoint from every reported suite and from "
        "the training-time evaluation.",
        "",
    ]
    if missing:
        lines += [f"**Missing runs** (not finished yet; `python baselines/run_results.py` "
                  f"trains them): {', '.join(missing)}.", ""]  # fmt: skip
    lines += [
        "## Ceilings and baselines",
        "",
        "Ceiling: the fraction of cases certified dockable in the mode's shipped labels "
        "(`truck_env/labels/`; residual mode steers through FLC_C, so it has setpoint mode's).",
        "",
        "| policy | mode | dynamics | " + " | ".join(lab) + " |",
        "|---|---|---|" + "---|" * len(lab),
    ]
    for dyn in dyns:
        for mode in ("steer", "setpoint"):
            cells = [ceil.get((dyn, mode, lb)) for lb in lab]
            txt = " | ".join("-" if c is None else f"{c:.3f}" for c in cells)
            lines.append(f"| **ceiling** | {mode} | {dyn} | {txt} |")
    for (name, dyn), m in sorted(baselines.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        mode = "hitch" if name == "flc-t" else "setpoint"
        lines.append(f"| {name} | {mode} | {dyn} | "
                     + " | ".join(_fmt_rate(m[lb]) for lb in lab) + " |")  # fmt: skip
    lines += [
        "",
        "## Mean +- sd over seeds",
        "",
        "| config | algo | mode | dynamics | seeds | "
        + " | ".join(lab)
        + " | wall s per run (mean) |",
        "|---|---|---|---|---|" + "---|" * (len(lab) + 1),
    ]
    for name in sorted({r["config"] for r in runs}):
        rs = [r for r in runs if r["config"] == name]
        r0 = rs[0]
        lines.append(
            f"| `{name}` | {r0['algo']} | {r0['mode']} | {r0['dynamics']} | "
            + ",".join(str(r["seed"]) for r in sorted(rs, key=lambda r: r["seed"]))
            + " | "
            + " | ".join(_mean_sd([r["metrics"][lb]["success_rate"] for r in rs]) for lb in lab)
            + f" | {np.mean([r['wall_s'] for r in rs]):.0f} |"
        )
    vlab = [v[0] for v in VALIDATION]
    lines += [
        "",
        "## Every run",
        "",
        "| config | seed | "
        + " | ".join(lab)
        + " | "
        + " | ".join(vlab)
        + " | training steps | agent at | train s | wall s |",
        "|---|---|" + "---|" * (len(lab) + len(vlab) + 4),
    ]
    for r in sorted(runs, key=lambda r: (r["config"], r["seed"])):
        m = r["metrics"]
        lines.append(
            f"| `{r['config']}` | {r['seed']} | "
            + " | ".join(_fmt_rate(m[lb]) for lb in lab + vlab)
            + f" | {r['timesteps']:,} | {_at(r.get('agent_timesteps'))} | "
            f"{r['train_wall_s']:.0f} | {r['wall_s']:.0f} |"
        )
    if shipped:
        lines += ["", "## Shipped agents (chosen on the validation suites, seed 777)", ""]
        for k, v in shipped.items():
            val = ", ".join(f"{a} {b:.3f}" for a, b in v["validation"].items())
            lines.append(f"- {k}: `{v['path']}` = `{v['config']}` seed {v['seed']} "
                         f"(validation: {val})")  # fmt: skip
    for k, rows in comparisons.items():
        lines += [
            "",
            f"### `{shipped[k]['path']}` ({k}), paired on the same cases",
            "",
            "McNemar's exact test; `b`: cases only the baseline docked, `c`: only the agent. "
            "`planner (labels)`: the reference planner's certified docking sequences (the "
            "ceiling's cases).",
            "",
            "| suite | baseline | baseline | agent | difference | b | c | p | significant |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for c in rows:
            lines.append(
                f"| {c['suite']} | {c['baseline']} | {c['baseline_rate']:.3f} | "
                f"{c['agent_rate']:.3f} | {c['success_diff']:+.3f} | {c['mcnemar']['b']} | "
                f"{c['mcnemar']['c']} | {c['mcnemar']['p']:.3g} | "
                f"{'yes' if c['significant'] else 'no'} |"
            )
    if robust:
        names = [p.name for p in PERTURBATIONS]
        lab_r, n_r, e_r, s_r, t_r = ROBUST_SUITE
        lines += [
            "",
            "## Robustness of the shipped agents",
            "",
            f"`{lab_r}` (= {n_r} --episodes {e_r} --seed {s_r} --tolerance {t_r}) under each "
            "perturbation of `truck_env.benchmark.robust` (what `truck-env eval --robust` "
            "runs; noise seed 0): the success rate and its paired change against the same "
            "policy on the nominal rig (`*`: McNemar p < 0.05). The ceiling certifies the "
            "nominal rig only. "
            + "; ".join(f"`{p.name}`: {p.description}" for p in PERTURBATIONS)
            + ".",
            "",
            "| policy | mode | dynamics | nominal | " + " | ".join(names) + " |",
            "|---|---|---|---|" + "---|" * len(names),
        ]
        for r in robust:
            cells = []
            for n in names:
                e = r["perturbed"][n]
                star = "*" if e["significant"] else ""
                cells.append(f"{e['success_rate']:.3f} ({e['change']:+.3f}{star})")
            lines.append(f"| {r['policy']} | {r['mode']} | {r['dynamics']} | "
                         f"{r['nominal']:.3f} | " + " | ".join(cells) + " |")  # fmt: skip
    lines += ["", "## Targets (from the runs above)", ""]
    lines += _targets([r for r in runs if not r["config"].endswith(SCRATCH)], shipped,
                      comparisons, ceil)  # fmt: skip
    if scratch:
        lines += ["", "## From scratch (no planner, no demonstrations, no transfer)", ""]
        lines += _scratch_lines(runs, scratch, ceil)
    lines += ["", "![learning curves](learning_curves.png)", ""]
    (out / "RESULTS.md").write_text("\n".join(lines))
    print(f"wrote {out / 'RESULTS.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
