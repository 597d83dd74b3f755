"""Trains every configuration with several seeds, evaluates every final model and the fuzzy
baseline on the same suites, and writes ``baselines/results/RESULTS.md``, ``results.json`` and
``learning_curves.png``; copies the best ``setpoint`` PPO agent per dynamics model to
``baselines/models/``.

    python baselines/run_results.py                     # everything in baselines/configs
    python baselines/run_results.py --configs ppo_setpoint_paper --seeds 0 1 2
    python baselines/run_results.py --timesteps 50000   # a quick look (not for RESULTS.md)
    python baselines/run_results.py --reuse --reevaluate  # same agents, current simulator

Every number in RESULTS.md comes from this script and the committed configs.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

from truck_env.evaluation import (
    Policy,
    compare,
    evaluate,
    load_sb3,
    machine,
    make_suite,
    resolve_policies,
)
from truck_env.training.config import load_config
from truck_env.training.sb3 import train

HERE = Path(__file__).resolve().parent
#: (label, suite name, episodes, seed, tolerance). Evaluation seeds differ from the
#: training-time evaluation seed (12345) in the configs.
SUITES = [
    ("grid", "grid", 0, 0, "standard"),
    ("random", "random", 2000, 0, "standard"),
    ("random strict", "random", 2000, 0, "strict"),
    ("hard", "hard", 2000, 0, "standard"),
]


def _evaluate(policy: Policy, dynamics: str) -> dict[str, dict]:
    out = {}
    for label, name, episodes, seed, tol in SUITES:
        suite = make_suite(name, episodes=episodes or 1000, seed=seed)
        rep = evaluate([policy], suite, dynamics=(dynamics,), tolerance=tol, progress=False)
        out[label] = rep["policies"][0]["metrics"]
    return out


BASELINES = ("fuzzy", "fuzzy-tuned", "flc-t")


def _compare_shipped(path: Path, dynamics: str) -> list[dict]:
    """The shipped model against each fuzzy baseline, paired on every suite's cases."""
    agent = load_sb3(str(path), "PPO", "setpoint")
    agent.name = path.stem
    rows = []
    for label, name, episodes, seed, tol in SUITES:
        suite = make_suite(name, episodes=episodes or 1000, seed=seed)
        pols = resolve_policies(["fuzzy", "fuzzy-tuned"]) + [agent]
        rep = evaluate(pols, suite, dynamics=(dynamics,), tolerance=tol, progress=False)
        res = {r["name"]: r for r in rep["policies"]}
        for base in ("fuzzy", "fuzzy-tuned"):
            c = compare(res[base], res[agent.name])
            rows.append({
                "suite": label, "baseline": base, "agent": agent.name,
                "baseline_rate": res[base]["metrics"]["success_rate"],
                "agent_rate": res[agent.name]["metrics"]["success_rate"], **c,
            })  # fmt: skip
    return rows


def _fmt_rate(m: dict) -> str:
    lo, hi = m["success_ci95"]
    return f"{m['success_rate']:.3f} [{lo:.3f}, {hi:.3f}]"


def _plot(runs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[dict]] = {}
    for r in runs:
        groups.setdefault(r["config"], []).append(r)
    n = len(groups)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.4 * rows), squeeze=False)
    for ax, (name, rs) in zip(axes.flat, sorted(groups.items()), strict=False):
        for r in rs:
            ev = r["evaluations"]
            if ev:
                ax.plot([e["timesteps"] for e in ev], [e["success_rate"] for e in ev],
                        marker="o", ms=3, label=f"seed {r['seed']}")  # fmt: skip
        fuzzy = rs[0]["fuzzy_train_eval"]
        if fuzzy is not None:
            ax.axhline(fuzzy, color="black", ls="--", lw=1, label="fuzzy cascade")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("timesteps")
        ax.ticklabel_format(style="sci", axis="x", scilimits=(0, 0))
        ax.set_ylabel("success (random, 500 seeded cases)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _rank(run: dict) -> tuple[float, float]:
    m = run["metrics"]
    return (m["random"]["success_rate"], m["random strict"]["success_rate"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--configs", nargs="*", help="config names (default: all)")
    p.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    p.add_argument("--timesteps", type=int, help="override every config's budget")
    p.add_argument("--runs", default="runs/results", help="training run directories")
    p.add_argument("--out", default=str(HERE / "results"))
    p.add_argument("--no-ship", action="store_true", help="do not copy models to baselines/models")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="keep the trained runs of <out>/results.json; redo only the baselines, the\n"
        "comparisons and the report",
    )
    p.add_argument(
        "--reevaluate",
        action="store_true",
        help="with --reuse: evaluate every kept run's saved model again with the current core\n"
        "(after a change to the simulation's numerics); training is not redone",
    )
    args = p.parse_args(argv)
    if args.reevaluate and not args.reuse:
        p.error("--reevaluate needs --reuse")

    names = args.configs or sorted(c.stem for c in (HERE / "configs").glob("*.toml"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    runs = []
    previous = json.loads((out / "results.json").read_text()) if args.reuse else None
    if previous is not None:
        runs = previous["runs"]
        names = []
        if args.reevaluate:
            for r in runs:
                if not Path(r["model"]).is_file():
                    p.error(f"--reevaluate: the model of {r['config']} seed {r['seed']} is "
                            f"missing ({r['model']}); train again instead")  # fmt: skip
            for r in runs:
                policy = load_sb3(r["model"], r["algo"], r["mode"])
                policy.name = r["config"]
                r["metrics"] = _evaluate(policy, r["dynamics"])
                print(f"== {r['config']} seed {r['seed']}: "
                      + ", ".join(f"{k} {_fmt_rate(m)}" for k, m in r["metrics"].items()),
                      flush=True)  # fmt: skip
    for name in names:
        cfg = load_config(HERE / "configs" / f"{name}.toml")
        for seed in args.seeds:
            print(f"== {name} seed {seed}", flush=True)
            s = train(cfg, seed=seed, total_timesteps=args.timesteps,
                      out=Path(args.runs) / f"{name}-s{seed}")  # fmt: skip
            env = cfg["env"]
            policy = load_sb3(s["model"], cfg["algo"], env["action_mode"])
            policy.name = name
            metrics = _evaluate(policy, env.get("dynamics", "paper"))
            runs.append({
                "config": name, "algo": cfg["algo"], "mode": env["action_mode"],
                "dynamics": env.get("dynamics", "paper"), "seed": seed,
                "timesteps": s["total_timesteps"], "wall_s": s["wall_s"], "model": s["model"],
                "evaluations": s["evaluations"], "fuzzy_train_eval": s["fuzzy"],
                "metrics": metrics,
            })  # fmt: skip
            print("   " + ", ".join(f"{k} {_fmt_rate(m)}" for k, m in metrics.items()), flush=True)
    train_wall = (
        previous.get("train_wall_s", 0.0) if previous else round(time.perf_counter() - t_all, 1)
    )
    baselines = {}
    for dyn in sorted({r["dynamics"] for r in runs}):
        for name in BASELINES:
            baselines[(name, dyn)] = _evaluate(resolve_policies([name])[0], dyn)

    shipped = previous["shipped"] if previous else {}
    if not args.no_ship and previous is None:
        models = HERE / "models"
        models.mkdir(exist_ok=True)
        for dyn in sorted({r["dynamics"] for r in runs}):
            cands = [r for r in runs if r["dynamics"] == dyn and r["mode"] == "setpoint"
                     and r["algo"] == "PPO"]  # fmt: skip
            if not cands:
                continue
            best = max(cands, key=_rank)
            dest = models / f"ppo_setpoint_{dyn}.zip"
            shutil.copyfile(best["model"], dest)
            shipped[dyn] = {"config": best["config"], "seed": best["seed"], "path": str(dest)}

    comparisons = {dyn: _compare_shipped(Path(v["path"]), dyn) for dyn, v in shipped.items()}
    # When the kept agents were last evaluated: "trained" (by the run that trained them) or
    # "reevaluated" (by --reevaluate, with a later core).
    evaluated = "reevaluated" if args.reevaluate else (
        previous.get("agents_evaluated", "trained") if previous else "trained")  # fmt: skip
    _plot(runs, out / "learning_curves.png")
    (out / "results.json").write_text(json.dumps({
        "machine": machine(), "suites": SUITES, "runs": runs, "shipped": shipped,
        "train_wall_s": train_wall, "comparisons": comparisons, "agents_evaluated": evaluated,
        "baselines": {f"{k[0]} ({k[1]})": v for k, v in baselines.items()},
    }, indent=1, default=str))  # fmt: skip
    lines = [
        "# Results: RL agents against the fuzzy baseline",
        "",
        f"Machine: {machine()}. Wall time of the training and evaluation runs: "
        f"{train_wall:.0f} s. Produced by `python baselines/run_results.py` (then "
        "`--reuse` to refresh the baselines and comparisons) from the configs in "
        "`baselines/configs/`."
        + (
            " The agents' evaluations were redone with the current simulator "
            "(`--reuse --reevaluate`, after the switch to `detmath` trigonometry); their "
            "training, and so the learning curves, ran on the earlier one, whose steps differ "
            "from the current ones by about one ulp."
            if evaluated == "reevaluated"
            else ""
        ),
        "",
        "Suites (the same cases for every policy): "
        + "; ".join(
            f"`{lab}` = {n}{f' --episodes {e}' if e else ''} --seed {s} --tolerance {t}"
            for lab, n, e, s, t in SUITES
        )  # fmt: skip
        + ". Success rate with its Wilson 95% interval; |x|, |alpha|: mean final errors at "
        "the dock line on `random`.",
        "",
        "| policy | mode | dynamics | seed | "
        + " | ".join(s[0] for s in SUITES)
        + " | abs x | abs alpha | training steps | wall s |",
        "|" + "---|" * (8 + len(SUITES)),
    ]
    for (name, dyn), m in sorted(baselines.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        mode = "hitch" if name == "flc-t" else "setpoint"
        r = m["random"]
        kind = "tuned by `truck-env tune`" if name == "fuzzy-tuned" else "hand-designed"
        lines.append(
            f"| {name} ({kind}) | {mode} | {dyn} | - | "
            + " | ".join(_fmt_rate(m[s[0]]) for s in SUITES)
            + f" | {r['final_abs_x_mean']:.3f} | {r['final_abs_alpha_mean']:.3f} | - | - |"
        )
    for r in sorted(runs, key=lambda r: (r["dynamics"], r["config"], r["seed"])):
        m = r["metrics"]["random"]
        ax = "-" if m["final_abs_x_mean"] is None else f"{m['final_abs_x_mean']:.3f}"
        aa = "-" if m["final_abs_alpha_mean"] is None else f"{m['final_abs_alpha_mean']:.3f}"
        lines.append(
            f"| {r['algo']} `{r['config']}` | {r['mode']} | {r['dynamics']} | {r['seed']} | "
            + " | ".join(_fmt_rate(r["metrics"][s[0]]) for s in SUITES)
            + f" | {ax} | {aa} | {r['timesteps']} | {r['wall_s']:.0f} |"
        )
    lines += ["", "Mean success over seeds:", "",
              "| config | " + " | ".join(s[0] for s in SUITES) + " |",
              "|---|" + "---|" * len(SUITES)]  # fmt: skip
    for name in sorted({r["config"] for r in runs}):
        rs = [r for r in runs if r["config"] == name]
        lines.append(f"| `{name}` | " + " | ".join(
            f"{np.mean([r['metrics'][s[0]]['success_rate'] for r in rs]):.3f}" for s in SUITES
        ) + " |")  # fmt: skip
    if shipped:
        lines += [
            "",
            "Shipped models (best `setpoint` PPO seed per dynamics, by `random` success):",
            "",
        ]
        lines += [f"- `{v['path'].split('baselines/')[-1]}`: `{v['config']}` seed {v['seed']}"
                  for v in shipped.values()]  # fmt: skip
    for dyn, rows in comparisons.items():
        lines += [
            "",
            f"Shipped `ppo_setpoint_{dyn}` against the fuzzy baselines ({dyn} dynamics), paired "
            "on the same cases (McNemar's exact test; `b`: cases only the baseline docked, "
            "`c`: only the agent):",
            "",
            "| suite | baseline | baseline success | agent success | difference | b | c | p | "
            "significant |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for c in rows:
            lines.append(
                f"| {c['suite']} | {c['baseline']} | {c['baseline_rate']:.3f} | "
                f"{c['agent_rate']:.3f} | {c['success_diff']:+.3f} | {c['mcnemar']['b']} | "
                f"{c['mcnemar']['c']} | {c['mcnemar']['p']:.3g} | "
                f"{'yes' if c['significant'] else 'no'} |"
            )
    lines += ["", "## Reading the results", ""]
    for dyn, rows in comparisons.items():
        fz = baselines[("fuzzy", dyn)]
        n_rand = round(fz["random"]["success_rate"] * fz["random"]["n"])
        better = [r for r in rows if r["significant"] and r["success_diff"] > 0]
        worse = [r for r in rows if r["significant"] and r["success_diff"] < 0]
        lines.append(
            f"- {dyn} dynamics: the hand-designed cascade docks {n_rand} of "
            f"{fz['random']['n']} `random` cases"
            + (
                ", so no agent can be significantly better there; "
                if n_rand == fz["random"]["n"]
                else "; "
            )
            + "the shipped agent is significantly better on "
            + (", ".join(f"`{r['suite']}` (vs {r['baseline']})" for r in better) or "no suite")
            + " and significantly worse on "
            + (", ".join(f"`{r['suite']}` (vs {r['baseline']})" for r in worse) or "no suite")
            + "."
        )
    lines += ["", "![learning curves](learning_curves.png)", ""]
    (out / "RESULTS.md").write_text("\n".join(lines))
    print(f"wrote {out / 'RESULTS.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
