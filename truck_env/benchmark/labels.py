"""Feasibility labels of a suite: what is possible, as a versioned, verifiable file.

``certify`` searches every case of a built-in suite with the reference planner
(``truck_core::planner``, a stated seed and budget) and labels it:

- ``dockable``: with its proof, the action sequence from the exact start; replayed through a
  fresh ``TruckTrailerEnv`` it docks at its last action, bit for bit;
- ``unproven``: no docking sequence found within the budget; the best attempt is stored;
- ``infeasible``: only with a stored proof (``proof``): an interval branch-and-bound tree over
  steering intervals on equations (2) to (7) (``truck_core::infeasible``, its format there)
  showing that every action sequence leaves the workspace or jackknifes before the dock line;
  ``verify`` rechecks it with the same interval arithmetic. In steer mode the steering is any
  theta within +-30 degrees. In setpoint mode it is what FLC_C makes of a setpoint within +-30
  degrees, ``theta = FLC_C(beta' - beta)``, bounded soundly over each box of hitch angles
  (``TrackerBound``: FLC_C's centroid bounded over cells of its input), so the 30-degree cap on
  beta' counts; and a tree's leaf may be ``V``: a value table (``ValueTable``, its grid and
  horizon stored in the file under ``search.infeasibility.table`` and rebuilt by ``verify``)
  bounds from below how far toward a side wall every action sequence takes the rig within its
  horizon, and the box's distance to that wall is less. A steer-mode proof is also a
  setpoint-mode one. Residual mode's setpoint, FLC_T's beta' plus the action clamped to +-30
  degrees, is one of setpoint mode's, tracked by the same FLC_C: a setpoint-mode
  ``infeasible`` holds in residual mode too, but a setpoint ``dockable`` sequence does not
  replay there (the actions mean other setpoints).

## Label file (``schema: "truck-env/labels/1"``)

```
{"schema": "truck-env/labels/1",
 "suite": {"name", "version", "params", "n", "digest"},   # digest: sha256 of the cases' float64
 "task": {"dynamics", "mode", "tolerance", "tol_x", "tol_alpha", "max_steps"},
 "search": {"method": "truck_core::planner", "seed", "budget",
            "infeasibility": {"method": "truck_core::infeasible", "depth", "nodes",
                              setpoint mode: "steering": "flc_c",
                              "table": {"steps", "cell_alpha", "cell_beta", "piece"}}},
 "truck_env_version", "action_scale": 16384,
 "counts": {"dockable", "unproven", "infeasible"},
 "cases": [{"case", "start": [x, y, alpha, beta], "label", "outcome", "steps",
            "actions": base64 of little-endian int16 k, the actions being k / action_scale,
            "proof": the infeasibility tree (infeasible cases only)}, ...]}
```

Setpoint-mode labels are for the shipped FLC_C as the inner loop. The file holds no timings,
so the same command writes the same bytes. Every read of a label file (``load``: ``--labels``,
``--verify`` and the shipped files ``shipped`` finds) checks it whole (``check``) before
anything is taken from it: the schema and the suite's identity, the task's fields, case ids
integers in ``[0, n)``, each once, so all ``n`` are there, each start equal to the suite's case
bit for bit, every label one of ``LABELS`` and ``counts`` equal to the labels' tallies; a file
that fails is refused with one line naming it and its first problem, so no ceiling is ever
computed from an unchecked file. ``verify`` replays every stored sequence in a fresh
env (dockable ones must dock at their last action, unproven ones must end as stored) and
rechecks every infeasibility proof, after checking the file is for this truck-env's version of
the suite (``LabelMismatch`` otherwise). ``report_ceiling`` scores an eval report against the
labels.
"""

from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truck_env import _core
from truck_env.benchmark.suites import VERSIONS, Suite, make_suite
from truck_env.config import make_config
from truck_env.env import TruckTrailerEnv
from truck_env.fileio import parse_json, read_bounded

SCHEMA = "truck-env/labels/1"
LABELS = ("dockable", "unproven", "infeasible")
SCALE = int(_core.PLANNER_ACTION_SCALE)
#: The infeasibility search's limits: steps ahead, nodes per case.
PROOF_DEPTH, PROOF_NODES = 8, 200000
#: Setpoint mode's value table: steps ahead, cell widths (heading, hitch angle) and steering
#: piece width in degrees (``truck_core::infeasible::TableSpec``).
PROOF_TABLE = {"steps": 32, "cell_alpha": 0.1, "cell_beta": 0.125, "piece": 0.5}
#: Where the shipped label files live (package data).
SHIPPED = Path(__file__).resolve().parent.parent / "labels"


class LabelMismatch(ValueError):
    """A label file for another suite version, other cases or another schema."""


def digest(cases: np.ndarray) -> str:
    """sha256 of the cases as contiguous float64 (n, 4)."""
    a = np.ascontiguousarray(np.asarray(cases, dtype="<f8").reshape(-1, 4))
    return hashlib.sha256(a.tobytes()).hexdigest()


def encode_actions(actions: np.ndarray) -> str:
    k = np.rint(np.asarray(actions, dtype=np.float64) * SCALE)
    if np.any(k / SCALE != actions) or np.any(np.abs(k) > SCALE):
        raise ValueError("actions must be multiples of 1/16384 in [-1, 1]")
    return base64.b64encode(k.astype("<i2").tobytes()).decode("ascii")


def decode_actions(text: str) -> np.ndarray:
    raw = base64.b64decode(text.encode("ascii"), validate=True)
    if len(raw) % 2:
        raise ValueError("actions: an odd number of bytes")
    return np.frombuffer(raw, dtype="<i2").astype(np.float64) / SCALE


@dataclass(frozen=True)
class Task:
    dynamics: str = "paper"
    mode: str = "steer"
    tolerance: str = "standard"
    tol_x: float | None = None
    tol_alpha: float | None = None
    max_steps: int = 1000

    def config(self):
        return make_config(
            dynamics=self.dynamics,
            tolerance=self.tolerance,
            tol_x=self.tol_x,
            tol_alpha=self.tol_alpha,
            max_episode_steps=self.max_steps,
        )

    def describe(self) -> dict[str, Any]:
        cfg = self.config()
        return {
            "dynamics": self.dynamics,
            "mode": self.mode,
            "tolerance": self.tolerance,
            "tol_x": cfg.tol_x,
            "tol_alpha": cfg.tol_alpha,
            "max_steps": self.max_steps,
        }


def _suite_block(suite: Suite) -> dict[str, Any]:
    return {
        "name": suite.name,
        "version": suite.version,
        "params": dict(suite.params),
        "n": len(suite),
        "digest": digest(suite.cases),
    }


def certify(suite: Suite, task: Task, *, seed: int = 0, budget: int = 20000) -> dict[str, Any]:
    """The label file (a dict) of ``suite`` under ``task``, searched with the planner."""
    if task.mode not in ("steer", "setpoint"):
        raise ValueError(f"certify runs in mode steer or setpoint, not {task.mode!r}")
    for name, v in (("seed", seed), ("budget", budget)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"invalid {name} = {v!r}: allowed an integer >= 0")
    planner = _core.Planner(task.config(), task.mode, None, seed, budget)
    plans = planner.plan_many(np.ascontiguousarray(suite.cases, dtype=np.float64))
    table = _table_args(PROOF_TABLE) if task.mode == "setpoint" else None
    cases, counts = [], dict.fromkeys(LABELS, 0)
    for i, (actions, outcome, _value, _rollouts) in enumerate(plans):
        start = tuple(float(v) for v in suite.cases[i])
        label, proof = ("dockable" if outcome == "docked" else "unproven"), None
        if label == "unproven":
            proof = planner.prove_infeasible(start, PROOF_DEPTH, PROOF_NODES, table)
            if proof is not None:
                label = "infeasible"
        counts[label] += 1
        case = {
            "case": i,
            "start": list(start),
            "label": label,
            "outcome": outcome,
            "steps": len(actions),
            "actions": encode_actions(actions),
        }
        if proof is not None:
            case["proof"] = proof
        cases.append(case)
    infeasibility = {
        "method": "truck_core::infeasible",
        "depth": PROOF_DEPTH,
        "nodes": PROOF_NODES,
    }
    if task.mode == "setpoint":
        infeasibility |= {"steering": "flc_c", "table": dict(PROOF_TABLE)}
    return {
        "schema": SCHEMA,
        "suite": _suite_block(suite),
        "task": task.describe(),
        "search": {
            "method": "truck_core::planner",
            "seed": seed,
            "budget": budget,
            "infeasibility": infeasibility,
        },
        "truck_env_version": _core.__version__,
        "action_scale": SCALE,
        "counts": counts,
        "cases": cases,
    }


def _table_args(spec: Any) -> tuple[int, float, float, float]:
    """A value table's spec (``search.infeasibility.table``) as ``_core``'s tuple."""
    try:
        steps, ca, cb, piece = (spec[k] for k in ("steps", "cell_alpha", "cell_beta", "piece"))
    except (KeyError, TypeError) as e:
        raise ValueError(f"malformed value table {spec!r} (missing {e})") from None
    if isinstance(steps, bool) or not isinstance(steps, int):
        raise ValueError(f"malformed value table {spec!r}: steps must be an integer")
    for v in (ca, cb, piece):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"malformed value table {spec!r}: widths must be numbers")
    return (steps, float(ca), float(cb), float(piece))


def dumps(labels: dict[str, Any]) -> str:
    """The label file's text: one case per line, the same bytes for the same labels."""
    head = {k: v for k, v in labels.items() if k != "cases"}
    lines = [json.dumps(c, separators=(",", ":")) for c in labels["cases"]]
    text = json.dumps(head, indent=1)[:-2] + ',\n "cases": [\n'
    return text + ",\n".join(lines) + "\n ]\n}\n"


#: A label file larger than this is refused before it is read (a 2000-case file is ~1.3 MB).
MAX_LABEL_BYTES = 64 * 2**20
_TASK_KEYS = {"dynamics": str, "mode": str, "tolerance": str, "tol_x": (int, float),
              "tol_alpha": (int, float), "max_steps": int}  # fmt: skip
# Checked label files by the sha256 of their bytes: the check is a function of the bytes and
# of this truck-env's suites alone, so bytes read again in one process are not rechecked.
_CHECKED: dict[bytes, dict[str, Any]] = {}


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check(data: Any, where: str) -> dict[str, Any]:
    """Checks a parsed label file whole; returns it or raises ``LabelMismatch`` (another
    schema, suite version or cases) or ``ValueError`` naming ``where`` and the first problem:
    the schema and the suite's identity (name, version, params, n, digest of this
    truck-env's cases), the task's fields, then every case: an object with an integer id in
    ``[0, n)`` seen once (all ``n`` ids present), its start equal to the suite's case bit for
    bit, a label of ``LABELS``; and ``counts`` equal to the labels' tallies."""
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        got = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise LabelMismatch(f"{where}: schema {got!r}, expected {SCHEMA!r}")
    s = data.get("suite")
    if not isinstance(s, dict):
        raise ValueError(f"{where}: malformed label file: 'suite' is not an object")
    for k, kind in (("name", str), ("version", str), ("n", int), ("digest", str)):
        if not isinstance(s.get(k), kind) or isinstance(s.get(k), bool):
            raise ValueError(
                f"{where}: malformed label file: suite.{k} missing or not a {kind.__name__}"
            )
    name, version, n, dig = s["name"], s["version"], s["n"], s["digest"]
    params = s.get("params", {})
    if not isinstance(params, dict) or not all(_is_int(v) for v in params.values()):
        raise ValueError(f"{where}: malformed label file: suite.params {params!r}")
    if name not in VERSIONS:
        raise LabelMismatch(f"{where}: labels for suite {name!r}, which truck-env does not have")
    if version != VERSIONS[name]:
        raise LabelMismatch(
            f"{where}: labels for suite version {version}, this truck-env has {VERSIONS[name]}"
        )
    try:
        suite = make_suite(name, **params) if params else make_suite(name)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: malformed label file: suite.params {params!r} ({e})") from None
    if len(suite) != n or digest(suite.cases) != dig:
        raise LabelMismatch(f"{where}: labels for other cases than suite {version} {params}")
    task = data.get("task")
    if not isinstance(task, dict):
        raise ValueError(f"{where}: malformed label file: 'task' is not an object")
    if set(task) != set(_TASK_KEYS):
        raise ValueError(
            f"{where}: malformed label file: task keys {sorted(task)}, expected "
            f"{sorted(_TASK_KEYS)}"
        )
    for k, kind in _TASK_KEYS.items():
        v = task.get(k)
        if not isinstance(v, kind) or isinstance(v, bool):
            raise ValueError(
                f"{where}: malformed label file: task.{k} missing or of the wrong type"
            )
    if task["mode"] not in ("steer", "setpoint") or task["dynamics"] not in ("paper", "kinematic"):
        raise ValueError(
            f"{where}: task mode {task['mode']!r}, dynamics {task['dynamics']!r}: allowed modes "
            "steer, setpoint and dynamics paper, kinematic"
        )
    cases = data.get("cases")
    if not isinstance(cases, list):
        raise ValueError(f"{where}: malformed label file: 'cases' is not a list")
    if len(cases) != n:
        raise LabelMismatch(f"{where}: {len(cases)} cases, suite {version} {params} has {n}")
    seen = np.zeros(n, dtype=bool)
    ids = np.empty(n, dtype=np.int64)
    starts = []
    tally = dict.fromkeys(LABELS, 0)
    number = (float, int)
    for k, c in enumerate(cases):
        if not isinstance(c, dict):
            raise ValueError(f"{where}: cases[{k}] is not an object")
        i = c.get("case")
        if not _is_int(i) or not 0 <= i < n:
            raise ValueError(f"{where}: cases[{k}]: case id {i!r}: allowed an integer in [0, {n})")
        if seen[i]:
            raise ValueError(f"{where}: cases[{k}]: case {i} appears twice")
        seen[i] = True
        ids[k] = i
        start = c.get("start")
        if not (type(start) is list and len(start) == 4 and all(type(v) in number for v in start)):
            raise ValueError(f"{where}: case {i}: start {start!r} is not 4 numbers")
        starts.append(start)
        label = c.get("label")
        if label not in LABELS:
            raise ValueError(
                f"{where}: case {i}: unknown label {label!r}: allowed {', '.join(LABELS)}"
            )
        tally[label] += 1
    # Bit for bit: the float64 patterns, so -0.0 is not 0.0.
    got = np.array(starts, dtype="<f8").view("<u8")
    want = np.ascontiguousarray(suite.cases, dtype="<f8").view("<u8")[ids]
    bad = np.flatnonzero((got != want).any(axis=1))
    if bad.size:
        i = int(ids[bad[0]])
        raise ValueError(
            f"{where}: case {i}: start {starts[bad[0]]!r} is not the suite's case {i} "
            f"{[float(v) for v in suite.cases[i]]}"
        )
    counts = data.get("counts")
    if counts != tally:
        raise ValueError(f"{where}: counts {counts!r} differ from the cases' labels {tally}")
    return data


def load(path: str | Path) -> dict[str, Any]:
    """A label file, read bounded (a regular file of at most ``MAX_LABEL_BYTES``) and checked
    whole (``check``). The same bytes read again in one process are not checked again (the
    check depends on nothing else); the dict returned is then shared: do not change it."""
    p = Path(path)
    try:
        raw = read_bounded(p, "label file", MAX_LABEL_BYTES)
    except FileNotFoundError:
        raise FileNotFoundError(f"label file not found: {p}") from None
    return _load_bytes(p, raw)


def _load_bytes(p: Path, raw: bytes) -> dict[str, Any]:
    key = hashlib.sha256(raw).digest()
    if key in _CHECKED:
        return _CHECKED[key]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{p}: not a JSON label file: not UTF-8 text ({e.reason})") from None
    try:
        # ``check`` reads every part it keeps, so no depth walk over the whole file.
        data = parse_json(text, str(p), depth=False)
    except ValueError as e:
        raise ValueError(f"{p}: not a JSON label file: {str(e).removeprefix(f'{p}: ')}") from None
    check(data, str(p))
    _CHECKED[key] = data
    return data


def _env(task: dict[str, Any]) -> TruckTrailerEnv:
    return TruckTrailerEnv(
        action_mode=task["mode"],
        dynamics=task["dynamics"],
        tol_x=task["tol_x"],
        tol_alpha=task["tol_alpha"],
        max_episode_steps=task["max_steps"],
    )


def replay(env: TruckTrailerEnv, start, actions: np.ndarray) -> tuple[str, int]:
    """Replays ``actions`` from ``start``; ``(outcome, actions used)``, stopping at the end
    of the episode (``running`` if the actions run out first)."""
    env.reset(options={"state": tuple(float(v) for v in start)})
    outcome = "running"
    for k, a in enumerate(actions):
        _, _, term, trunc, info = env.step(np.array([a], dtype=np.float64))
        if term or trunc:
            return info["outcome"], k + 1
    return outcome, len(actions)


def verify(data: dict[str, Any]) -> list[str]:
    """Replays every stored sequence in a fresh env; one line per case that fails."""
    env = _env(data["task"])
    t = data["task"]
    checker = _core.Planner(
        make_config(
            dynamics=t["dynamics"],
            tol_x=t["tol_x"],
            tol_alpha=t["tol_alpha"],
            max_episode_steps=t["max_steps"],
        ),
        t["mode"],
    )
    suite = data["suite"]
    cases = make_suite(suite["name"], **suite["params"]).cases
    spec = data.get("search", {}).get("infeasibility", {}).get("table")
    failures = []
    for c in data["cases"]:
        i = c.get("case")
        try:
            label = c["label"]
            actions = decode_actions(c["actions"])
            if label not in LABELS:
                raise ValueError(f"unknown label {label!r}")
            if not np.array_equal(np.asarray(c["start"], dtype=np.float64), cases[i]):
                raise ValueError("start differs from the suite's case")
        except (KeyError, TypeError, ValueError, IndexError) as e:
            failures.append(f"case {i}: malformed ({e})")
            continue
        if label == "infeasible":
            proof = c.get("proof")
            if not isinstance(proof, str) or not _check_proof(checker, cases[i], proof, spec):
                failures.append(f"case {i}: the infeasibility proof does not hold")
            continue
        outcome, used = replay(env, cases[i], actions)
        if label == "dockable" and not (outcome == "docked" and used == len(actions)):
            failures.append(
                f"case {i}: dockable proof ended {outcome} after {used} of {len(actions)} actions"
            )
        elif label == "unproven" and (outcome, used) != (c.get("outcome"), len(actions)):
            failures.append(
                f"case {i}: stored attempt ended {outcome} after {used} of {len(actions)} "
                f"actions, not {c.get('outcome')}"
            )
    env.close()
    return failures


def _check_proof(checker, start, proof: str, spec: Any) -> bool:
    """Rechecks one infeasibility proof; the value table (built once per checker, for the
    first proof with a ``V`` leaf) only where the proof uses it."""
    table = None
    if "V" in proof:
        if spec is None:
            return False
        try:
            table = _table_args(spec)
        except ValueError:
            return False
    try:
        return checker.check_infeasible(tuple(float(v) for v in start), proof, table)
    except ValueError:
        return False


def _head(text: str) -> dict[str, Any]:
    """A label file's fields before its cases (the whole file if it is not in ``dumps``'s
    layout)."""
    cut = text.find(',\n "cases": [')
    return json.loads(text[:cut] + "\n}" if cut >= 0 else text)


def shipped(suite: Suite) -> list[tuple[Path, dict[str, Any]]]:
    """The shipped label files (path, data) for this suite's version and cases, each checked
    whole (``load``); a shipped file that cannot be read or fails the check is refused
    (``ValueError`` naming it), not skipped."""
    if not SHIPPED.is_dir():
        return []
    dig, out = digest(suite.cases), []
    for p in sorted(SHIPPED.glob("*.json")):
        raw = read_bounded(p, "label file", MAX_LABEL_BYTES)
        try:
            head = _head(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
            head = None
        if not isinstance(head, dict) or not isinstance(head.get("suite"), dict):
            _load_bytes(p, raw)  # the whole file's first problem, named
            continue
        s = head["suite"]
        if (
            head.get("schema") == SCHEMA
            and s.get("version") == suite.version
            and s.get("digest") == dig
        ):
            out.append((p, _load_bytes(p, raw)))
    return out


def check_matches(data: dict[str, Any], suite: Suite, config: dict[str, Any], where: str) -> None:
    """Refuses (``LabelMismatch``) labels of other cases, tolerances or step limit than an
    eval report's."""
    if data["suite"]["version"] != suite.version or data["suite"]["digest"] != digest(suite.cases):
        raise LabelMismatch(
            f"{where}: labels for {data['suite']['version']} {data['suite'].get('params', {})}, "
            f"not this run's suite {suite.version} {suite.params}"
        )
    t = data["task"]
    for k, mine in (("tol_x", config["tol_x"]), ("tol_alpha", config["tol_alpha"])):
        if t[k] != mine:
            raise LabelMismatch(f"{where}: labels for {k} {t[k]:g}, this run has {mine:g}")
    if t["max_steps"] != config["max_steps"]:
        raise LabelMismatch(
            f"{where}: labels for max_steps {t['max_steps']}, this run has {config['max_steps']}"
        )
    if t["dynamics"] not in config["dynamics"]:
        raise LabelMismatch(
            f"{where}: labels for dynamics {t['dynamics']}, this run has "
            f"{', '.join(config['dynamics'])}"
        )


def report_ceiling(
    report: dict[str, Any], suite: Suite, labels: list[tuple[str, dict[str, Any]]]
) -> dict[str, Any] | None:
    """The ceiling block of an eval report: for each (policy, dynamics) row the labels of its
    dynamics, tolerances and step limit in its own action mode (else in steer mode, the
    largest action space: setpoint and residual steer through it), success on the
    certified-dockable cases and the gap to the ceiling (ceiling minus success rate).
    ``None`` if no labels fit."""
    cfg = report["config"]
    usable = [
        (str(w), d)
        for w, d in labels
        if d["task"]["tol_x"] == cfg["tol_x"]
        and d["task"]["tol_alpha"] == cfg["tol_alpha"]
        and d["task"]["max_steps"] == cfg["max_steps"]
        and d["suite"]["digest"] == digest(suite.cases)
    ]
    rows, used = [], {}
    for r in report["policies"]:
        pick = None
        for mode in (r["mode"], "steer"):
            if mode == "steer" or r["mode"] in ("steer", "setpoint", "residual"):
                pick = next(
                    ((w, d) for w, d in usable
                     if d["task"]["dynamics"] == r["dynamics"] and d["task"]["mode"] == mode),
                    None,
                )  # fmt: skip
            if pick is not None:
                break
        if pick is None:
            continue
        w, d = pick
        dockable = {c["case"] for c in d["cases"] if c["label"] == "dockable"}
        docked = {e["case"] for e in r["episodes"] if e["outcome"] == "docked"}
        ceiling = len(dockable) / d["suite"]["n"]
        used[w] = {
            "file": Path(w).name,
            "suite": d["suite"]["version"],
            "params": d["suite"].get("params", {}),
            "task": d["task"],
            "counts": d["counts"],
            "ceiling": ceiling,
        }
        hit = len(docked & dockable)
        rows.append({
            "name": r["name"],
            "dynamics": r["dynamics"],
            "mode": r["mode"],
            "labels": Path(w).name,
            "labels_mode": d["task"]["mode"],
            "dockable": len(dockable),
            "docked_of_dockable": hit,
            "success_on_dockable": hit / len(dockable) if dockable else None,
            "ceiling": ceiling,
            "gap_to_ceiling": ceiling - r["metrics"]["success_rate"],
        })  # fmt: skip
    if not rows:
        return None
    return {"labels": list(used.values()), "policies": rows}


def format_ceiling(block: dict[str, Any]) -> str:
    """The ceiling block as text lines below the eval table."""
    lines = []
    for lab in block["labels"]:
        c, t = lab["counts"], lab["task"]
        lines.append(
            f"ceiling ({lab['file']}: {t['dynamics']}, {t['mode']}): {c['dockable']} of "
            f"{c['dockable'] + c['unproven'] + c['infeasible']} certified dockable "
            f"({lab['ceiling']:.3f}), {c['unproven']} unproven, {c['infeasible']} infeasible"
        )
    w = max(len(r["name"]) for r in block["policies"])
    for r in block["policies"]:
        sod = r["success_on_dockable"]
        lines.append(
            f"  {r['name']:<{w}} ({r['dynamics']}, {r['mode']}): "
            f"{'-' if sod is None else format(sod, '.3f')} on the {r['dockable']} dockable "
            f"({r['docked_of_dockable']} docked), gap to the {r['labels_mode']} ceiling "
            f"{r['gap_to_ceiling']:+.3f}"
        )
    return "\n".join(lines)
