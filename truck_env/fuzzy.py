"""Fuzzy controllers in FLL (fuzzylite's language), inferred in Rust.

```python
from truck_env.fuzzy import FuzzyController
flc_t = FuzzyController.default("flc_t")
flc_t.infer(x=40.0, alpha=10.0)                  # beta' in degrees
flc_t.infer(x=np.array([...]), alpha=np.array([...]))  # batched, in Rust
mine = FuzzyController.from_fll("my_flc_t.fll")  # a path, or FLL text
```
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np

from truck_env import _core

__all__ = ["PRESETS", "FuzzyController", "load_fll"]

#: Controller presets: ``hand`` is the hand-designed pair embedded in the Rust crate
#: (``rust_core/controllers``); ``tuned`` is the pair ``truck-env tune`` produced from it
#: (``truck_env/presets/tuned``), with the same rules.
PRESETS = ("hand", "tuned")
_PRESET_DIR = Path(__file__).resolve().parent / "presets"


#: An FLL file larger than this is refused before it is read.
MAX_FLL_BYTES = 2**20


def load_fll(source: str | os.PathLike[str]) -> str:
    """FLL text from a path, or ``source`` itself when it already is FLL text."""
    if isinstance(source, str) and not source.strip():
        raise ValueError("FLL source is empty: give a path or FLL text")
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and "\n" not in source and not source.lstrip().startswith("Engine")
    ):
        path = Path(source)
        try:
            st = path.stat()
        except FileNotFoundError:
            raise FileNotFoundError(f"FLL file not found: {path}") from None
        except OSError as e:
            raise ValueError(f"{path}: cannot read the FLL file ({e.strerror or e})") from None
        # Regular files only (a FIFO or device would block or never end), and bounded.
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{path}: not a regular file (an FLL file is expected)")
        if st.st_size > MAX_FLL_BYTES:
            raise ValueError(f"{path}: {st.st_size} bytes, an FLL file is at most {MAX_FLL_BYTES}")
        try:
            return path.read_text(encoding="utf-8")
        except UnicodeDecodeError as e:
            raise ValueError(f"{path}: not a text FLL file ({e.reason})") from e
    if not isinstance(source, str):
        raise TypeError(f"FLL source must be a path or text, got {type(source).__name__}")
    return source


class FuzzyController:
    """A Mamdani fuzzy controller: min AND, min implication, max aggregation, exact centroid.

    Inputs outside a variable's range are clamped to it. When no rule fires the output is the
    output's ``default`` (or its range midpoint) and ``infer(..., return_fired=True)`` says so.
    """

    def __init__(self, engine: _core.Engine, source: str | None = None):
        self._engine = engine
        self.source = source

    @classmethod
    def from_fll(cls, source: str | os.PathLike[str]) -> FuzzyController:
        """Reads FLL from a path or text. Errors (``ValueError``) give the line number."""
        text = load_fll(source)
        where = f"{source}: " if text is not source else ""
        try:
            engine = _core.Engine.from_fll(text)
        except ValueError as e:
            raise ValueError(f"{where}{e}") from None
        return cls(engine, str(source) if where else None)

    @classmethod
    def default(cls, which: str, preset: str = "hand") -> FuzzyController:
        """The shipped FLC_T (``"flc_t"``) or FLC_C (``"flc_c"``) of ``preset`` (``"hand"``,
        the hand-designed pair, or ``"tuned"``)."""
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}: allowed {', '.join(map(repr, PRESETS))}")
        if preset == "hand":
            return cls(_core.Engine.default(which))
        if which not in ("flc_t", "flc_c"):
            raise ValueError(f"unknown default controller {which!r}: allowed 'flc_t' or 'flc_c'")
        return cls.from_fll(_PRESET_DIR / preset / f"{which}.fll")

    def to_fll(self) -> str:
        return self._engine.to_fll()

    @property
    def engine(self) -> _core.Engine:
        return self._engine

    @property
    def name(self) -> str:
        return self._engine.name

    @property
    def inputs(self) -> list[str]:
        return list(self._engine.input_names)

    @property
    def input_ranges(self) -> dict[str, tuple[float, float]]:
        return dict(zip(self._engine.input_names, self._engine.input_ranges, strict=True))

    @property
    def output(self) -> str:
        return self._engine.output_name

    @property
    def output_range(self) -> tuple[float, float]:
        return self._engine.output_range

    @property
    def rules(self) -> list[str]:
        return list(self._engine.rules)

    def _matrix(self, args, kwargs) -> tuple[np.ndarray, tuple[int, ...]]:
        names = self.inputs
        if args and kwargs:
            raise TypeError("pass inputs either by position or by name, not both")
        if args:
            if len(args) != len(names):
                raise TypeError(f"{self.name} takes {len(names)} inputs ({', '.join(names)})")
            values = dict(zip(names, args, strict=True))
        else:
            missing = [n for n in names if n not in kwargs]
            unknown = [k for k in kwargs if k not in names]
            if missing or unknown:
                raise TypeError(
                    f"{self.name} takes inputs {names}; missing {missing}, unknown {unknown}"
                )
            values = kwargs
        arrays = [np.asarray(values[n], dtype=np.float64) for n in names]
        try:
            arrays = np.broadcast_arrays(*arrays)
        except ValueError as e:
            raise ValueError(f"inputs of {self.name} do not broadcast together: {e}") from None
        shape = arrays[0].shape
        return np.stack([a.reshape(-1) for a in arrays], axis=1), shape

    def infer(self, *args, return_fired: bool = False, **inputs):
        """The crisp output for scalar or array inputs (by name or in input order)."""
        m, shape = self._matrix(args, inputs)
        values, fired = self._engine.infer(np.ascontiguousarray(m))
        if shape == ():
            out = (float(values[0]), bool(fired[0]))
        else:
            out = (values.reshape(shape), fired.reshape(shape))
        return out if return_fired else out[0]

    def firing_strengths(self, *args, **inputs) -> np.ndarray:
        """Each rule's firing strength, shape ``inputs_shape + (n_rules,)``."""
        m, shape = self._matrix(args, inputs)
        s = self._engine.firing_strengths(np.ascontiguousarray(m))
        return s.reshape(shape + (s.shape[1],))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FuzzyController) and self._engine == other._engine

    def __hash__(self) -> int:
        return hash(self.to_fll())

    def __reduce__(self):
        return (_from_text, (self.to_fll(),))

    def __repr__(self) -> str:
        return (
            f"FuzzyController({self.name!r}, inputs={self.inputs}, output={self.output!r}, "
            f"rules={len(self.rules)})"
        )


def _from_text(text: str) -> FuzzyController:
    return FuzzyController(_core.Engine.from_fll(text))


def as_controller(value, which: str) -> FuzzyController:
    """A controller from None (the default), a FuzzyController, a path or FLL text."""
    if value is None:
        return FuzzyController.default(which)
    if isinstance(value, FuzzyController):
        return value
    return FuzzyController.from_fll(value)
