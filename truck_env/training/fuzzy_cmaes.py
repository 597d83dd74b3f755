"""CMA-ES over the membership-function breakpoints of FLC_T and FLC_C (``truck-env tune``).

The rule tables stay the paper's (Tables 2 and 3); only the numbers in the ``term:`` lines of
the two FLL files move. The objective is the cascade's docking success on a training suite of
seeded states drawn from the ``hard`` distribution with seeds disjoint from the evaluation
suites' (``--train-seed``, default 777; ``truck-env eval`` uses seed 0 unless told), counted
twice: once under the standard tolerances and once under the strict ones, so that tuning
rewards precision as well as reach. Each term's points are kept in order (sorted) and every
candidate is a valid FLL file read by the same Rust reader.

    truck-env tune --out truck_env/presets/tuned

writes ``flc_t.fll`` and ``flc_c.fll`` (with a header saying how they were made) and prints
the objective before and after. The shipped tuned pair is the ``fuzzy-tuned`` policy of
``truck-env eval``.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass

import numpy as np

from truck_env.evaluation.policy import resolve_policies
from truck_env.evaluation.runner import evaluate
from truck_env.evaluation.suites import make_suite
from truck_env.fuzzy import FuzzyController

TERM = re.compile(r"^(\s*term:\s+\w+\s+(?:Triangle|Trapezoid))((?:\s+[-+0-9.eE]+)+)\s*$")


@dataclass
class Template:
    """An FLL text with the numbers of its ``term:`` lines pulled out."""

    lines: list[str]
    slots: list[tuple[int, str, int]]  # (line index, prefix, number of points)
    values: np.ndarray
    scale: np.ndarray  # the width of each point's variable range

    @classmethod
    def from_fll(cls, text: str) -> Template:
        lines = text.splitlines()
        slots, values, scale = [], [], []
        width = 1.0
        for i, line in enumerate(lines):
            r = re.match(r"^\s*range:\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)", line)
            if r:
                width = float(r.group(2)) - float(r.group(1))
            m = TERM.match(line)
            if m:
                pts = [float(v) for v in m.group(2).split()]
                slots.append((i, m.group(1), len(pts)))
                values += pts
                scale += [width] * len(pts)
        return cls(lines, slots, np.array(values), np.array(scale))

    def render(self, values: np.ndarray, header: str = "") -> str:
        out = list(self.lines)
        k = 0
        for i, prefix, n in self.slots:
            pts = np.sort(values[k : k + n])
            k += n
            out[i] = prefix + "".join(f" {v:.3f}" for v in pts)
        body = "\n".join(out) + "\n"
        return (header + body) if header else body


def objective(flc_t: str, flc_c: str, suite, dynamics: str = "paper") -> float:
    """Docked fraction under standard plus under strict tolerances (0 to 2)."""
    policies = resolve_policies(["fuzzy"], fll_t=flc_t, fll_c=flc_c)
    total = 0.0
    for tol in ("standard", "strict"):
        rep = evaluate(policies, suite, dynamics=(dynamics,), tolerance=tol, progress=False)
        total += rep["policies"][0]["metrics"]["success_rate"]
    return total


def tune(
    iterations: int = 40,
    episodes: int = 300,
    train_seed: int = 777,
    sigma: float = 0.005,
    seed: int = 0,
    dynamics: str = "paper",
    start: tuple[str, str] | None = None,
    log=print,
) -> dict:
    import cma

    suite = make_suite("hard", episodes=episodes, seed=train_seed)
    t_text = start[0] if start else FuzzyController.default("flc_t").to_fll()
    c_text = start[1] if start else FuzzyController.default("flc_c").to_fll()
    tt, tc = Template.from_fll(t_text), Template.from_fll(c_text)
    x0 = np.concatenate([tt.values / tt.scale, tc.values / tc.scale])
    n_t = len(tt.values)

    def texts(z: np.ndarray) -> tuple[str, str]:
        return tt.render(z[:n_t] * tt.scale), tc.render(z[n_t:] * tc.scale)

    def f(z: np.ndarray) -> float:
        try:
            a, b = texts(np.asarray(z))
            FuzzyController.from_fll(a), FuzzyController.from_fll(b)
        except ValueError:
            return 2.0  # an invalid engine scores as a complete failure
        return 2.0 - objective(a, b, suite, dynamics)

    t0 = time.perf_counter()
    base = 2.0 - f(x0)
    log(f"start: objective {base:.4f} (standard + strict success on {suite.version}, "
        f"{len(suite.cases)} cases, seed {train_seed})")  # fmt: skip
    es = cma.CMAEvolutionStrategy(x0, sigma, {"seed": seed + 1, "verbose": -9})
    for it in range(iterations):
        zs = es.ask()
        es.tell(zs, [f(z) for z in zs])
        best = 2.0 - es.result.fbest
        log(f"iteration {it + 1}/{iterations}: best {best:.4f} ({time.perf_counter() - t0:.0f} s)")
    z = es.result.xbest if es.result.fbest < 2.0 - base else x0
    a, b = texts(np.asarray(z))
    return {
        "flc_t": a,
        "flc_c": b,
        "start": base,
        "best": 2.0 - f(z),
        "evaluations": es.result.evaluations,
        "wall_s": time.perf_counter() - t0,
        "suite": suite.describe() | {"cases": len(suite.cases)},
    }
