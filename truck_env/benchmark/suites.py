"""Benchmark suites: fixed, versioned lists of initial states ``(x, y, alpha, beta)``.

Units are the paper's: lengths, and angles in degrees. Every suite is deterministic: the same
name, ``episodes`` and ``seed`` always give the same cases, in the same order, on every
machine (numpy's ``default_rng`` is PCG64, whose stream numpy keeps stable).

- ``paper`` (3 cases): the starts of the paper's Figs 9 to 11: (80, 180, 60, 30),
  (-40, 170, 20, 15), (-60, 120, 30, 0).
- ``grid`` (135 cases): x in {-80, -60, ..., 80} x y in {100, 150, 200} x alpha in
  {-60, -30, 0, 30, 60}, beta = 0.
- ``random`` (N cases): uniform, x in [-80, 80], y in [100, 200], alpha in [-60, 60],
  beta in [-30, 30] (the env's reset distribution).
- ``hard`` (N cases): uniform, x in [-100, 100], y in [40, 200], alpha in [-90, 90],
  beta in [-45, 45].

``grid`` order: x outermost, then y, then alpha (``itertools.product(xs, ys, alphas)``).

``random`` and ``hard`` draw with ``rng = numpy.random.default_rng(seed)`` in this fixed
order: all N values of x (``rng.uniform(lo, hi, N)``), then all N of y, then alpha, then beta.
So case i depends on N (N is part of the suite's identity, as the seed is).

``load_suite_file(path)`` reads users' own suites:

- CSV with the header ``x,y,alpha,beta`` (columns in any order, extra columns ignored; blank
  lines and lines starting with ``#`` skipped);
- JSON: a list whose items are ``[x, y, alpha, beta]`` or ``{"x": .., "y": .., "alpha": ..,
  "beta": ..}``.

Every state must lie in the workspace: ``|x| <= 100``, ``0 < y <= 300``, ``|alpha| <= 180``,
``|beta| <= 90``. Errors are ``ValueError("file:line: ...")`` naming the bad row.
"""

from __future__ import annotations

import contextlib
import csv
import gc
import io
import itertools
import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from truck_env import _core
from truck_env.config import STATE_NAMES as COLUMNS
from truck_env.config import validate_state
from truck_env.fileio import read_bounded

__all__ = ["SUITES", "Suite", "load_suite_file", "make_suite", "validate_state"]

SUITES = ("paper", "grid", "random", "hard")

# Bump a suite's version whenever its cases change.
VERSIONS = {"paper": "paper/1", "grid": "grid/1", "random": "random/1", "hard": "hard/1"}

PAPER_CASES = ((80.0, 180.0, 60.0, 30.0), (-40.0, 170.0, 20.0, 15.0), (-60.0, 120.0, 30.0, 0.0))
GRID_X = tuple(float(x) for x in range(-80, 81, 20))
GRID_Y = (100.0, 150.0, 200.0)
GRID_ALPHA = (-60.0, -30.0, 0.0, 30.0, 60.0)


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pauses the cyclic garbage collector for what is built inside (many new lists or dicts
    with no reference cycles, such as a suite's cases as lists or the episode records): each
    allocation burst would otherwise start collections over every tracked object alive,
    the records of a large evaluation included (0.5 s of a 100k-case report). Restores the
    collector's previous state, also on an error."""
    paused = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()


# The core's reset boxes: (x, y, alpha, beta) ranges; random is the env's reset distribution.
RANDOM_BOUNDS = _core.RESET_RANGES["random"]
HARD_BOUNDS = _core.RESET_RANGES["hard"]


@dataclass(frozen=True)
class Suite:
    """A named, versioned list of initial states, ``cases`` of shape (n, 4), float64."""

    name: str
    version: str
    cases: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.cases)

    def describe(self) -> dict[str, Any]:
        """The suite as the JSON report lists it (its cases included)."""
        with gc_paused():  # 4 x n floats in n lists, no cycles
            cases = np.asarray(self.cases, dtype=np.float64).tolist()
        return {
            "name": self.name,
            "version": self.version,
            "params": dict(self.params),
            "n": len(self),
            "cases": cases,
        }


def _uniform(bounds, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cols = [rng.uniform(lo, hi, n) for lo, hi in bounds]
    return np.column_stack(cols).astype(np.float64)


def make_suite(name: str, episodes: int = 1000, seed: int = 0) -> Suite:
    """The built-in suite ``name``; ``episodes`` and ``seed`` matter for random and hard."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}: allowed {', '.join(SUITES)} or --suite-file")
    if name == "paper":
        return Suite(name, VERSIONS[name], np.array(PAPER_CASES, dtype=np.float64))
    if name == "grid":
        rows = [(x, y, a, 0.0) for x, y, a in itertools.product(GRID_X, GRID_Y, GRID_ALPHA)]
        return Suite(name, VERSIONS[name], np.array(rows, dtype=np.float64))
    if isinstance(episodes, bool) or not isinstance(episodes, int | np.integer) or episodes < 1:
        raise ValueError(f"invalid episodes = {episodes!r}: allowed an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"invalid seed = {seed!r}: allowed an integer >= 0")
    bounds = RANDOM_BOUNDS if name == "random" else HARD_BOUNDS
    cases = _uniform(bounds, int(episodes), int(seed))
    return Suite(name, VERSIONS[name], cases, {"episodes": int(episodes), "seed": int(seed)})


def _read_csv(text: str, where: str) -> list[tuple[float, ...]]:
    lines = text.splitlines()
    header_at = None
    for i, line in enumerate(lines):
        if line.strip() and not line.lstrip().startswith("#"):
            header_at = i
            break
    if header_at is None:
        raise ValueError(f"{where}: no cases (expected a header x,y,alpha,beta and rows)")
    header = [h.strip().lower() for h in next(csv.reader([lines[header_at]]))]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(
            f"{where}:{header_at + 1}: header must name columns x,y,alpha,beta "
            f"(missing {', '.join(missing)}), got {lines[header_at].strip()!r}"
        )
    idx = [header.index(c) for c in COLUMNS]
    rows = []
    for i in range(header_at + 1, len(lines)):
        line = lines[i]
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = next(csv.reader(io.StringIO(line)))
        if len(fields) < len(header):
            raise ValueError(
                f"{where}:{i + 1}: expected {len(header)} fields, got {len(fields)}: "
                f"{line.strip()!r}"
            )
        try:
            rows.append(validate_state([fields[j].strip() for j in idx]))
        except ValueError as e:
            raise ValueError(f"{where}:{i + 1}: {e}") from None
    return rows


def _read_json(text: str, where: str) -> list[tuple[float, ...]]:
    def line_of(pos: int) -> int:
        return text.count("\n", 0, pos) + 1

    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{where}:{e.lineno}: invalid JSON: {e.msg}") from None
    except RecursionError:
        raise ValueError(f"{where}: invalid JSON: nested too deeply") from None
    if not isinstance(data, list):
        raise ValueError(f"{where}:1: expected a JSON list of cases, got {type(data).__name__}")
    # Find where each top-level item starts, for line-numbered errors.
    dec = json.JSONDecoder()
    pos = text.index("[") + 1
    starts = []
    for _ in data:
        while text[pos] in " \t\r\n,":
            pos += 1
        starts.append(pos)
        _, pos = dec.raw_decode(text, pos)
    rows = []
    for k, (item, start) in enumerate(zip(data, starts, strict=True)):
        try:
            if isinstance(item, dict):
                missing = [c for c in COLUMNS if c not in item]
                if missing:
                    raise ValueError(f"case {k} lacks {', '.join(missing)}")
                rows.append(validate_state([item[c] for c in COLUMNS]))
            elif isinstance(item, list):
                rows.append(validate_state(item))
            else:
                raise ValueError(f"case {k} must be [x, y, alpha, beta] or an object, got {item!r}")
        except ValueError as e:
            raise ValueError(f"{where}:{line_of(start)}: {e}") from None
    return rows


#: A suite file larger than this is refused before it is read (about 400,000 cases).
MAX_SUITE_FILE_BYTES = 32 * 2**20


def load_suite_file(path: str | Path) -> Suite:
    """A suite from a CSV or JSON file (chosen by the ``.json`` suffix, else by content)."""
    p = Path(path)
    raw = read_bounded(p, "suite file", MAX_SUITE_FILE_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{p}: not a text file ({e.reason})") from None
    is_json = p.suffix.lower() == ".json" or text.lstrip().startswith("[")
    rows = _read_json(text, str(p)) if is_json else _read_csv(text, str(p))
    if not rows:
        raise ValueError(f"{p}: no cases")
    cases = np.array(rows, dtype=np.float64).reshape(-1, 4)
    digest = _digest(cases)
    return Suite(f"file:{p.name}", f"file/{digest}", cases, {"path": str(p)})


def _digest(cases: np.ndarray) -> str:
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(cases).tobytes()).hexdigest()[:12]
