"""Learned policies as ONNX files, evaluated in Rust (tract) without PyTorch.

``OnnxPolicy(path)`` reads a graph from observations ``(n, 4)`` float32 to actions ``(n, 1)``
float32, whatever wrote it (``truck-env export``, PyTorch, JAX through jax2onnx, TensorFlow
through tf2onnx, the ``onnx`` package's helpers). Loading refuses, with one ``ValueError``
line naming the file: a file over ``max_bytes`` (64 MiB by default; refused before it is
read), one that is not an ONNX model, an operator tract cannot run, weights stored outside
the file, another input or output signature. An ONNX file is data: loading it runs no code.

``predict`` has Stable-Baselines3's signature, so the policy steps the single env and the
vector env as an SB3 model does; ``run_episodes`` runs whole episodes in Rust (the evaluation
runner's fused backend, ``Policy.rust``). Both go through the same compiled graph, in blocks
of a fixed number of rows (zero-padded), so an observation's action does not depend on the
batch it comes in, its threads or the backend: the same report, bit for bit, from the single
env, the vector env and the fused runner, on 1 or 2 threads, run to run.

The action mode comes from the model's metadata (``truck_env.action_mode``, which
``truck-env export`` writes) or is given (``mode``); a given mode that contradicts the
metadata is refused.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from truck_env import _core
from truck_env.config import ACTION_MODES

#: The metadata key of the action mode a model was trained in.
MODE_KEY: str = getattr(_core, "ONNX_MODE_KEY", "truck_env.action_mode")
#: The default size cap of a model file, in bytes.
MAX_BYTES: int = getattr(_core, "ONNX_MAX_BYTES", 64 * 2**20)
#: Whether this build has the ONNX runtime (the cargo feature ``onnx``; every wheel has it,
#: ``./scripts/run`` only with ``TRUCK_ENV_ONNX=1``).
AVAILABLE: bool = hasattr(_core, "OnnxPolicy")


class OnnxPolicy:
    """An ONNX policy graph (see the module docstring)."""

    def __init__(
        self,
        path: str | os.PathLike,
        mode: str | None = None,
        *,
        max_bytes: int = MAX_BYTES,
    ):
        if mode is not None and mode not in ACTION_MODES:
            raise ValueError(f"unknown mode {mode!r}: allowed {', '.join(ACTION_MODES)}")
        if not isinstance(max_bytes, int) or isinstance(max_bytes, bool) or max_bytes < 1:
            raise ValueError(f"invalid max_bytes = {max_bytes!r}: allowed an integer >= 1")
        if not AVAILABLE:
            raise ValueError(
                "this build of truck-env has no ONNX runtime (built without the cargo feature "
                "onnx): install the wheel, or TRUCK_ENV_ONNX=1 ./scripts/run"
            )
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"model file not found: {self.path}")
        self._core = _core.OnnxPolicy(str(self.path), max_bytes)
        #: The model's ``metadata_props``.
        self.metadata: dict[str, str] = dict(self._core.metadata)
        declared = self.metadata.get(MODE_KEY)
        if declared is not None and declared not in ACTION_MODES:
            raise ValueError(
                f"{self.path}: metadata {MODE_KEY} {declared!r} is not one of "
                f"{', '.join(ACTION_MODES)}"
            )
        if mode is not None and declared is not None and mode != declared:
            raise ValueError(
                f"{self.path}: --mode {mode} contradicts the model's metadata {MODE_KEY} {declared}"
            )
        #: The action mode the actions are meant for.
        self.mode: str = mode or declared or "setpoint"

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for observations, as SB3's ``predict``: ``(4,)`` -> ``(1,)``, ``(n, 4)``
        -> ``(n, 1)`` float32; ``state`` is passed back (the graph keeps none)."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if obs.shape[-1:] != (4,) or obs.ndim not in (1, 2):
            raise ValueError(f"observations must have shape (4,) or (n, 4), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observations must be finite")
        a = self._core.act(np.ascontiguousarray(obs.reshape(-1, 4)))
        return (a[0] if single else a), state

    def __call__(self, observation):
        return self.predict(observation)[0]

    def run_episodes(
        self,
        config: _core.TaskConfig,
        cases: np.ndarray,
        action_mode: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
        seeds: Sequence[int] | None = None,
    ):
        """Whole episodes in Rust, as ``FLCTPolicy.run_episodes`` (the same tuple)."""
        cases = np.ascontiguousarray(np.asarray(cases, dtype=np.float64).reshape(-1, 4))
        return self._core.run_episodes(
            config,
            cases,
            action_mode,
            flc_c_fll,
            record_paths,
            seeds=None if seeds is None else [int(s) for s in seeds],
        )

    def __reduce__(self):
        # Pickled as its path (the distributed runner ships policies to workers).
        return (type(self), (str(self.path), self.mode))

    def __repr__(self) -> str:
        return f"OnnxPolicy({str(self.path)!r}, mode={self.mode!r})"
