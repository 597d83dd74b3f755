"""``truck-env eval``: benchmark controllers on seeded suites (``truck_env.benchmark``), report
(``truck_env.reporting``) and gate (``truck_env.gating``) the runs."""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
from pathlib import Path

from truck_env.benchmark import labels as lab
from truck_env.benchmark.resolve import SB3_ALGOS, resolve_policies
from truck_env.benchmark.robust import NAMES as PERTURBATIONS
from truck_env.benchmark.robust import format_robustness, robustness, select
from truck_env.benchmark.runner import BACKENDS, evaluate
from truck_env.benchmark.safe_load import ACTIVATIONS, parse_net_arch
from truck_env.benchmark.suites import SUITES, load_suite_file, make_suite
from truck_env.config import ACTION_MODES, make_config
from truck_env.gating import gate as gates
from truck_env.reporting.html import check_html_path, render_html
from truck_env.reporting.plots import check_extras, check_output_dir, plot_report, record_videos
from truck_env.reporting.report import format_markdown, format_table, public_report


def _net_arch(text: str) -> list[int]:
    try:
        return parse_net_arch(text)
    except ValueError as e:  # argparse then prints our message, not "invalid value"
        raise argparse.ArgumentTypeError(str(e).removeprefix("invalid --net-arch ")) from None


def add_parser(sub) -> argparse.ArgumentParser:
    """Adds ``truck-env eval`` to the CLI's subparsers."""
    e = sub.add_parser(
        "eval",
        help="benchmark controllers on a suite of initial states",
        description="Run controllers over a suite of initial states and report docking "
        "success, final errors, path ratio and docking error, with paired comparisons.",
    )
    g = e.add_argument_group("policies")
    g.add_argument(
        "--policy", action="append", default=[], metavar="NAME",
        help="fuzzy (the cascade), fuzzy-tuned (the tuned preset), flc-t (FLC_T alone, hitch "
        "mode), planner (the reference planner, steer mode; planner-setpoint in setpoint mode; "
        "one dynamics), "
        "module:function (a "
        "callable on observations (n, 4) -> actions (n, 1)), an ONNX policy .onnx or a model "
        ".zip; repeatable",
    )  # fmt: skip
    g.add_argument(
        "--compare", action="append", default=[], metavar="NAME",
        help="reference policy (shipped controllers), listed first; others are compared to it",
    )  # fmt: skip
    g.add_argument("--model", action="append", default=[], metavar="PATH",
                   help="an ONNX policy .onnx (run in Rust, no PyTorch; `truck-env export` "
                   "writes one) or a Stable-Baselines3 model .zip; repeatable")  # fmt: skip
    g.add_argument(
        "--algo",
        choices=SB3_ALGOS,
        type=str.upper,
        help="the model's algorithm (default: try PPO, SAC, TD3, A2C, DDPG)",
    )
    g.add_argument(
        "--mode",
        choices=ACTION_MODES,
        default=None,
        help="action mode of --model and module:function policies (setpoint, or a safe "
        "archive's manifest)",
    )
    g.add_argument(
        "--safe-load",
        action="store_true",
        help="read model zips without unpickling: only policy.pth (torch weights_only) into a "
        "freshly built policy declared by the archive's manifest.json or --algo/--net-arch/"
        "--activation/--mode; refuses anything else in the archive (make one with "
        "`truck-env export-safe`). The only safe way to evaluate an untrusted model",
    )
    g.add_argument(
        "--net-arch",
        type=_net_arch,
        metavar="N,N",
        help="with --safe-load and no manifest: hidden layer sizes, e.g. 64,64 (SB3's default "
        "for the algorithm)",
    )
    g.add_argument(
        "--activation",
        choices=tuple(ACTIVATIONS),
        help="with --safe-load and no manifest: activation function (SB3's default)",
    )
    g.add_argument("--fll-t", metavar="PATH", help="your FLC_T (FLL) for fuzzy and flc-t")
    g.add_argument("--fll-c", metavar="PATH", help="your FLC_C (FLL) for fuzzy")
    s = e.add_argument_group("suite")
    s.add_argument("--suite", choices=SUITES, default="grid", help="built-in suite (grid)")
    s.add_argument(
        "--suite-file",
        metavar="PATH",
        help="CSV (header x,y,alpha,beta) or JSON list of initial states",
    )
    s.add_argument("--episodes", type=int, default=1000, help="cases of random/hard (1000)")
    s.add_argument("--seed", type=int, default=0, help="seed of random/hard (0)")
    t = e.add_argument_group("task")
    t.add_argument(
        "--dynamics",
        action="append",
        choices=("paper", "kinematic", "both"),
        help="paper (default), kinematic or both; repeatable",
    )
    t.add_argument("--tolerance", choices=("standard", "strict"), default="standard")
    t.add_argument("--tol-x", type=float, help="docking tolerance on |x| (overrides preset)")
    t.add_argument("--tol-alpha", type=float, help="docking tolerance on |alpha|, degrees")
    t.add_argument("--max-steps", type=int, default=1000, help="step limit (1000)")
    t.add_argument(
        "--labels",
        metavar="FILE",
        help="feasibility labels (truck-env certify) of this suite: adds success on the "
        "certified-dockable cases and the gap to the ceiling (default: the shipped labels that "
        "match the suite, dynamics, mode, tolerance and step limit)",
    )
    t.add_argument(
        "--robust",
        action="store_true",
        help="also run every case under each robustness perturbation (perturbed rigs, "
        "observation noise, a steering rate limit) and report success per perturbation",
    )
    t.add_argument(
        "--perturbation",
        action="append",
        choices=PERTURBATIONS,
        metavar="NAME",
        help=f"with --robust: only these perturbations ({', '.join(PERTURBATIONS)}); repeatable",
    )
    t.add_argument(
        "--noise-seed",
        type=int,
        default=0,
        metavar="S",
        help="with --robust: seed of the observation noise (0)",
    )
    o = e.add_argument_group("output")
    o.add_argument("--json", metavar="PATH", help="write the JSON report (truck-env/eval/1)")
    o.add_argument("--markdown", metavar="PATH", help="write a Markdown summary")
    o.add_argument(
        "--html",
        metavar="PATH",
        help="write a self-contained HTML report: tables, success maps, failed cases (needs the "
        "html extra: jinja2, matplotlib)",
    )
    o.add_argument("--plot", metavar="DIR", help="write trajectory figures / success maps")
    o.add_argument(
        "--video",
        metavar="DIR",
        help="record the first --video-episodes cases of each policy as MP4 (Gymnasium's "
        "RecordVideo; needs the video extra: moviepy)",
    )
    o.add_argument("--video-episodes", type=int, default=3, metavar="N")
    o.add_argument(
        "--min-success",
        type=float,
        metavar="R",
        help="exit 1 if any policy's success rate is below R",
    )
    o.add_argument(
        "--junit",
        metavar="PATH",
        help="write JUnit XML: a testcase per policy x dynamics, failed by the gates",
    )
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    b = e.add_argument_group("regression gate")
    b.add_argument(
        "--baseline",
        metavar="REPORT.json",
        help="a stored report (truck-env/eval/1) of the same suite, tolerance, dynamics and "
        "step limit: exit 1 if any entry's success rate dropped significantly (McNemar, "
        "paired) or by more than --max-drop; exit 2 if the report does not match this run",
    )
    b.add_argument(
        "--alpha",
        type=float,
        metavar="A",
        help="with --baseline: significance level of a drop, 0 < A < 1 (0.05)",
    )
    b.add_argument(
        "--max-drop",
        type=float,
        metavar="D",
        help="with --baseline: also fail on any drop larger than D (a fraction in [0, 1])",
    )
    b.add_argument(
        "--write-baseline",
        metavar="PATH",
        help="store this run's report as a baseline, only when every gate passed (exit 0)",
    )
    o.add_argument("--backend", choices=BACKENDS, default="auto", help=argparse.SUPPRESS)
    r = e.add_argument_group("ray (the ray extra)")
    r.add_argument("--ray", action="store_true", help="shard the suite across Ray workers")
    r.add_argument("--address", help="with --ray: join a running cluster (auto, ray://...)")
    e.set_defaults(func=run)
    return e


def _check_args(args: argparse.Namespace) -> None:
    if args.min_success is not None and not 0.0 <= args.min_success <= 1.0:
        raise ValueError(f"invalid --min-success {args.min_success}: allowed 0 <= R <= 1")
    if args.baseline is None:
        for flag, v in (("--alpha", args.alpha), ("--max-drop", args.max_drop)):
            if v is not None:
                raise ValueError(f"{flag} needs --baseline")
    gates.check_thresholds(0.05 if args.alpha is None else args.alpha, args.max_drop)
    if args.perturbation and not args.robust:
        raise ValueError("--perturbation needs --robust")
    if not args.safe_load:
        for flag, v in (("--net-arch", args.net_arch), ("--activation", args.activation)):
            if v is not None:
                raise ValueError(f"{flag} needs --safe-load")
    for flag, path in (("--fll-t", args.fll_t), ("--fll-c", args.fll_c)):
        if path is not None and not Path(path).exists():
            raise FileNotFoundError(f"{flag} file not found: {path}")
    for flag in ("--json", "--markdown", "--junit", "--write-baseline"):
        path = getattr(args, flag[2:].replace("-", "_"))
        if path is not None:
            gates.check_output_path(path, flag)
    if args.html:
        check_html_path(args.html)
    for flag, d in (("--plot", args.plot), ("--video", args.video)):
        if d is not None:
            check_output_dir(d, flag)
    check_extras(plot=bool(args.plot), video=bool(args.video))
    summary = os.environ.get("GITHUB_STEP_SUMMARY")
    if summary:
        gates.check_output_path(summary, "GITHUB_STEP_SUMMARY")


def _append_summary(text: str) -> None:
    path = os.environ.get("GITHUB_STEP_SUMMARY")
    if not path:
        return
    try:
        with open(path, "a", encoding="utf-8") as f:
            f.write(text)
    except OSError as e:
        raise ValueError(f"GITHUB_STEP_SUMMARY: cannot append to {path}: {e.strerror}") from None


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    # Before any episode runs: a bad baseline file costs nothing.
    baseline = gates.load_baseline(args.baseline) if args.baseline else None
    labels = [(args.labels, lab.load(args.labels))] if args.labels else None
    if args.suite_file:
        suite = load_suite_file(args.suite_file)
    else:
        suite = make_suite(args.suite, episodes=args.episodes, seed=args.seed)
    if labels is None:
        # Read and checked whole before any episode runs: a broken file costs nothing.
        labels = lab.shipped(suite)
    names = list(args.policy)
    if not names and not args.model and not args.compare:
        names = ["fuzzy"]
    dyn: list[str] = []
    for d in args.dynamics or ["paper"]:
        dyn += ["paper", "kinematic"] if d == "both" else [d]
    dyn = list(dict.fromkeys(dyn))
    if {"planner", "planner-setpoint"} & set(names + list(args.compare)) and len(dyn) > 1:
        raise ValueError("--policy planner plans on one dynamics: give one --dynamics")
    task = {
        "dynamics": dyn[0],
        "tolerance": args.tolerance,
        "tol_x": args.tol_x,
        "tol_alpha": args.tol_alpha,
        "max_steps": args.max_steps,
    }
    policies = resolve_policies(
        names,
        models=args.model,
        compare_with=args.compare,
        fll_t=args.fll_t,
        fll_c=args.fll_c,
        algo=args.algo,
        mode=args.mode,
        safe_load=args.safe_load,
        net_arch=args.net_arch,
        activation=args.activation,
        task=task,
    )
    if args.labels:
        cfg = make_config(
            dynamics=dyn[0],
            tolerance=args.tolerance,
            tol_x=args.tol_x,
            tol_alpha=args.tol_alpha,
            max_episode_steps=args.max_steps,
        )
        want = {"tol_x": cfg.tol_x, "tol_alpha": cfg.tol_alpha, "max_steps": args.max_steps}
        lab.check_matches(labels[0][1], suite, {**want, "dynamics": dyn}, args.labels)
    run = evaluate
    if args.ray:
        from truck_env.benchmark.distributed import evaluate_distributed

        run = functools.partial(evaluate_distributed, address=args.address)
    report = run(
        policies,
        suite,
        dynamics=dyn,
        tolerance=args.tolerance,
        tol_x=args.tol_x,
        tol_alpha=args.tol_alpha,
        max_steps=args.max_steps,
        record_paths=bool(args.plot) and len(suite) <= 12,
        progress=False if args.no_progress else None,
        backend=args.backend,
    )
    ceiling = lab.report_ceiling(report, suite, labels)
    if ceiling is not None:
        report["ceiling"] = ceiling
    if args.robust:
        report["robustness"] = robustness(
            report,
            policies,
            suite,
            evaluate=run,
            perturbations=select(args.perturbation),
            noise_seed=args.noise_seed,
            dynamics=dyn,
            tolerance=args.tolerance,
            tol_x=args.tol_x,
            tol_alpha=args.tol_alpha,
            max_steps=args.max_steps,
            progress=False if args.no_progress else None,
            backend=args.backend,
        )
    public = public_report(report)
    result = None
    if baseline is not None:
        # A baseline of something else is exit 2 before anything is written.
        result = gates.gate(
            baseline,
            public,
            alpha=0.05 if args.alpha is None else args.alpha,
            max_drop=args.max_drop,
            path=args.baseline,
        )
    print(format_table(report))
    if ceiling is not None:
        print()
        print(lab.format_ceiling(ceiling))
    if "robustness" in report:
        print()
        print(format_robustness(report["robustness"], report))
    if result is not None:
        print()
        print(gates.format_gate(result))
    lines = []
    if args.min_success is not None:
        failing = [r for r in report["policies"] if r["metrics"]["success_rate"] < args.min_success]
        if failing:
            what = ", ".join(
                f"{r['name']} ({r['dynamics']}) {r['metrics']['success_rate']:.3f}" for r in failing
            )
            lines.append(f"success rate below --min-success {args.min_success:g}: {what}")
    if result is not None:
        lines += [f"regression: {r.line()}" for r in result.regressions]
    # Every output is made in memory first; the files are written only once all of them
    # exist, so a failure (exit 2 or 3) writes none. A failed gate (exit 1) writes the reports
    # that show why, but never --write-baseline: a failing run is not stored as a baseline.
    files: list[tuple[str, str, str]] = []
    if args.json:
        files.append((args.json, json.dumps(public, indent=1) + "\n", "--json"))
    if args.markdown:
        files.append((args.markdown, format_markdown(report), "--markdown"))
    if args.html:
        files.append((args.html, render_html(report, policies), "--html"))
    if args.junit:
        failures = gates.failure_reasons(public, result, args.min_success)
        files.append((args.junit, gates.junit_xml(public, failures, result), "--junit"))
    if args.write_baseline and not lines:
        files.append((args.write_baseline, json.dumps(public, indent=1) + "\n", "--write-baseline"))
    summary = gates.summary_markdown(report, result, lines)
    written = [args.html] if args.html else []
    if args.plot:
        written += [str(f) for f in plot_report(report, args.plot)]
    if args.video:
        written += [
            str(f)
            for f in record_videos(
                policies,
                suite.cases[: max(0, args.video_episodes)],
                args.video,
                dynamics=dyn,
                tolerance=args.tolerance,
                tol_x=args.tol_x,
                tol_alpha=args.tol_alpha,
                max_steps=args.max_steps,
            )
        ]
    for path, text, flag in files:
        gates.write_text_atomic(path, text, flag)
    for f in written:
        print(f"wrote {f}")
    _append_summary(summary)
    if args.write_baseline and lines:
        print(
            f"truck-env: not writing --write-baseline {args.write_baseline}: the gate failed",
            file=sys.stderr,
        )
    for line in lines:
        print(f"truck-env: {line}", file=sys.stderr)
    return 1 if lines else 0
