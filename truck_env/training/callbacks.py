"""What a run records while it trains (shared by ``training.sb3_train`` and ``training.distill``):
the periodic evaluation on the ``[eval]`` suites beside the fuzzy baseline (``SuiteEval``,
``eval_callback``, which also keeps the best checkpoint), the learning curve
(``evaluations.csv``) and the run summary (``train.json``)."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.benchmark.resolve import resolve_policies, sb3_policy
from truck_env.benchmark.runner import evaluate
from truck_env.reporting.report import machine
from truck_env.training.schema import eval_kwargs, eval_suites


class SuiteEval:
    """Evaluates a model on the ``[eval]`` table's fixed suites (``suites = ["hard",
    "random:strict"]``, each with the env's or its own tolerance), beside the fuzzy baseline on
    the same cases."""

    def __init__(self, env_cfg: dict[str, Any], eval_cfg: dict[str, Any]):
        self.mode = env_cfg.get("action_mode", "setpoint")
        base = eval_kwargs(env_cfg)
        self.suites = []
        for label, suite, tol in eval_suites(eval_cfg):
            kw = dict(base)
            if tol:
                kw.update(tolerance=tol, tol_x=None, tol_alpha=None)
            self.suites.append((label, suite, kw))
        self.label, self.suite, self.kw = self.suites[0]
        self._evaluate, self._policy = evaluate, sb3_policy
        self.fuzzy_all = {
            label: evaluate(resolve_policies(["fuzzy"]), suite, **kw)["policies"][0]["metrics"]
            for label, suite, kw in self.suites
        }
        self.fuzzy = self.fuzzy_all[self.label]

    def all(self, model) -> dict[str, dict[str, Any]]:
        """Metrics per suite label."""
        pol = self._policy(model, self.mode, "agent")
        return {
            label: self._evaluate([pol], suite, **kw)["policies"][0]["metrics"]
            for label, suite, kw in self.suites
        }

    def row(self, model, timesteps: int, t0: float) -> tuple[dict[str, Any], dict, float]:
        """One evaluation of ``model``: the learning-curve row (``timesteps``, the wall time
        since ``t0``, the first suite's rate and interval, the fuzzy baseline's, every suite's
        rate), the metrics per suite, and the score a best checkpoint is chosen by (the mean
        rate over the suites)."""
        per = self.all(model)
        m = per[self.label]
        row = {
            "timesteps": timesteps,
            "wall_s": round(time.perf_counter() - t0, 2),
            "success_rate": m["success_rate"],
            "ci_low": m["success_ci95"][0],
            "ci_high": m["success_ci95"][1],
            "fuzzy_success_rate": self.fuzzy["success_rate"],
        }
        if len(per) > 1:  # every suite's rate, the first's again under its label
            row.update({f"success {k}": v["success_rate"] for k, v in per.items()})
        return row, per, float(np.mean([v["success_rate"] for v in per.values()]))

    def __call__(self, model) -> dict[str, Any]:
        """Metrics on the first suite."""
        report = self._evaluate([self._policy(model, self.mode, "agent")], self.suite, **self.kw)
        return report["policies"][0]["metrics"]


def write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    """The learning curve as CSV, one column per key any row has (in first-seen order)."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def write_summary(config, seed, timesteps, wall, rows, suite_eval, run_dir: Path) -> dict:
    """The run summary, written to ``train.json`` (the same keys for every algorithm)."""
    summary = {
        "config": {k: v for k, v in config.items() if k != "name"},
        "name": config["name"],
        "seed": seed,
        "total_timesteps": int(timesteps),
        "wall_s": round(wall, 2),
        "machine": machine(),
        "evaluations": rows,
        "fuzzy": None if suite_eval is None else suite_eval.fuzzy["success_rate"],
        "fuzzy_all": None
        if suite_eval is None
        else {k: v["success_rate"] for k, v in suite_eval.fuzzy_all.items()},
        "model": str(run_dir / "model.zip"),
    }
    (run_dir / "train.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def eval_callback(
    run_dir: Path,
    suite_eval: SuiteEval | None,
    every: int,
    n_envs: int,
    t0: float,
    at_start: bool = False,
):
    """SB3's callbacks of a run: the periodic evaluation (``suite_eval`` every ``every`` steps,
    at the end and, with ``at_start``, at step 0; the best mean rate saved as
    ``best_model.zip``, the curve as ``evaluations.csv``) and the checkpoints. Returns the
    ``CallbackList`` and the evaluation callback (its ``rows``, its ``best``)."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

    class EvalOnSuite(BaseCallback):
        def __init__(self):
            super().__init__()
            self.best = -1.0
            self.rows: list[dict[str, Any]] = []
            self.next_at = every

        def _evaluate(self) -> None:
            row, per, score = suite_eval.row(self.model, self.num_timesteps, t0)
            self.rows.append(row)
            for k, v in per.items():
                self.logger.record(f"eval/success {k}", v["success_rate"])
                self.logger.record(f"eval/fuzzy {k}", suite_eval.fuzzy_all[k]["success_rate"])
            write_rows(run_dir / "evaluations.csv", self.rows)
            if score > self.best:  # the mean over the eval suites
                self.best = score
                self.model.save(run_dir / "best_model.zip")

        def _on_training_start(self) -> None:
            if at_start and suite_eval is not None:  # the start of a fine-tune, at step 0
                self._evaluate()

        def _on_step(self) -> bool:
            if suite_eval is not None and every > 0 and self.num_timesteps >= self.next_at:
                self.next_at += every
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            if suite_eval is not None and (
                not self.rows or self.rows[-1]["timesteps"] != self.num_timesteps
            ):
                self._evaluate()

    ckpt = CheckpointCallback(
        save_freq=max(every // n_envs, 1) if every > 0 else 10**9,
        save_path=str(run_dir / "checkpoints"),
        name_prefix="model",
    )
    evalcb = EvalOnSuite()
    return CallbackList([evalcb, ckpt]), evalcb
