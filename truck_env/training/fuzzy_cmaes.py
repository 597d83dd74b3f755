"""CMA-ES over the membership-function breakpoints of FLC_T and FLC_C (``truck-env tune``).

The rule tables stay the paper's (Tables 2 and 3); only the numbers in the ``term:`` lines of
the two FLL files move. The objective is the cascade's docking success on a training suite of
seeded states drawn from the ``hard`` distribution with seeds disjoint from the evaluation
suites' (``--train-seed``, default 777; ``truck-env eval`` uses seed 0 unless told), counted
twice: once under the standard tolerances and once under the strict ones, so that tuning
rewards precision as well as reach. Each term's points are kept in order (sorted) and every
candidate is an engine built and checked by the crate (``Engine.with_term_points``).

    truck-env tune --out truck_env/presets/tuned

writes ``flc_t.fll`` and ``flc_c.fll`` (with a header saying how they were made) and prints
the objective before and after. The shipped tuned pair is the ``fuzzy-tuned`` policy of
``truck-env eval``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from truck_env import _core
from truck_env.benchmark.resolve import resolve_policies
from truck_env.benchmark.runner import evaluate
from truck_env.benchmark.suites import make_suite
from truck_env.fuzzy import FuzzyController


@dataclass
class Template:
    """A controller with the points of its terms pulled out as one vector, read and written
    by the crate's FLL reader/writer (``Engine.term_points``/``with_term_points``): names,
    ranges and rules stay as they are."""

    engine: _core.Engine
    slots: list[tuple[str, str, int]]  # (variable, term, number of points), in order
    values: np.ndarray
    scale: np.ndarray  # the width of each point's variable range

    @classmethod
    def from_fll(cls, text: str) -> Template:
        engine = FuzzyController.from_fll(text).engine
        slots, values, scale = [], [], []
        for variable, (lo, hi), term, points in engine.term_points():
            slots.append((variable, term, len(points)))
            values += points
            scale += [hi - lo] * len(points)
        return cls(engine, slots, np.array(values), np.array(scale))

    def render(self, values: np.ndarray, header: str = "") -> str:
        """The FLL of the engine with ``values`` as its points (each term's points sorted,
        so every proposal keeps them in order, and rounded to 3 decimals); raises
        ``ValueError`` for points the engine refuses (a degenerate term)."""
        points, k = [], 0
        for _, _, n in self.slots:
            points.append([round(float(v), 3) for v in np.sort(values[k : k + n])])
            k += n
        body = self.engine.with_term_points(points).to_fll()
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
