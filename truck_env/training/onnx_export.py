"""``truck-env export``: a learned policy's deterministic actor as an ONNX graph, which
``truck_env.onnx.OnnxPolicy`` (``eval --model OUT.onnx``) runs in Rust without PyTorch.

The graph maps observations ``(n, 4)`` float32 to actions ``(n, 1)`` float32, exactly what
Stable-Baselines3's ``predict(obs, deterministic=True)`` computes:

- PPO, A2C (and DAgger, a PPO ``MlpPolicy``): the action net's mean (the odd actor's two
  passes, ``training.symmetric``), clipped to the action
  space ``[-1, 1]`` as ``predict`` clips it;
- SAC: the squashed mean, ``tanh(mu(latent))``, then ``predict``'s unscaling
  ``low + 0.5 * (a + 1) * (high - low)`` in the same float32 operations;
- TD3, DDPG: the actor (its last layer a tanh), unscaled likewise;
- a plain ``torch.nn.Module`` taking ``(n, 4)`` float32 to ``(n, 1)``: as it is.

The observations are the env's (already scaled to ``[-2, 2]``); a model trained behind an
observation normaliser has its normalisation folded in by the caller wrapping the module
(``truck_env.normalisation`` records what the graph does: ``none`` here). The model's
``metadata_props`` hold the action mode (``truck_env.action_mode``), the dynamics it was
trained on, the algorithm, the truck-env version and that note. Before writing, the export
checks that tract's run of the graph gives ``predict``'s actions on 4096 random
observations (to float32 rounding: the matrix products' reduction order differs from
PyTorch's), and writes atomically.

The architecture facts (which SB3 policies, spaces and extractors can be exported) are
``benchmark.safe_load``'s: ``safe_load.check_exportable``.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from truck_env import __version__
from truck_env.benchmark.models import load_sb3_model, one_torch_thread
from truck_env.config import ACTION_MODES
from truck_env.fileio import atomic_write

#: The ONNX opset of exported graphs (tract is tested on 9 to 18).
OPSET = 17
#: The largest difference an export may show between PyTorch's actions and tract's.
TOLERANCE = 1e-5


def _actor(policy: Any, algo: str):
    """The deterministic actor of an SB3 policy as a ``torch.nn.Module``."""
    import torch
    from torch import nn

    class Actor(nn.Module):
        def __init__(self):
            super().__init__()
            self.policy = policy

        def forward(self, obs):
            p = self.policy
            if algo in ("PPO", "A2C"):
                if hasattr(p, "odd_mean"):  # training.symmetric.OddActorCriticPolicy
                    return torch.clamp(p.odd_mean(obs), -1.0, 1.0)
                features = p.extract_features(obs, p.pi_features_extractor)
                mean = p.action_net(p.mlp_extractor.forward_actor(features))
                return torch.clamp(mean, -1.0, 1.0)
            if algo == "SAC":
                mean, _, _ = p.actor.get_action_dist_params(obs)  # the odd actor's too
                squashed = torch.tanh(mean)
            else:
                squashed = p.actor(obs)
            # SB3's unscale_action for Box(-1, 1), low + (0.5 * (a + 1) * (high - low)), in
            # predict's float32 operations (high - low = 2 and low = -1 exactly).
            return -1.0 + (0.5 * (squashed + 1.0) * 2.0)

    return Actor().eval()


def _write(module, dst: Path, metadata: dict[str, str]) -> bytes:
    """The ONNX bytes of ``module`` with ``metadata``; torch's TorchScript exporter
    (``dynamo=False``: it needs no onnxscript)."""
    try:
        import onnx
        import torch
    except ImportError:
        raise ValueError("export needs torch and onnx: pip install 'truck-env[sb3,onnx]'") from None
    buf = io.BytesIO()
    dummy = torch.zeros((2, 4), dtype=torch.float32)
    with torch.no_grad(), one_torch_thread(), warnings.catch_warnings():
        # torch 2.9+ calls the TorchScript exporter legacy; it is the one that needs no
        # onnxscript, and its graphs of these actors are plain Gemm/Relu/Tanh/Clip.
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        torch.onnx.export(
            module,
            (dummy,),
            buf,
            input_names=["obs"],
            output_names=["action"],
            dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )
    model = onnx.load_from_string(buf.getvalue())
    model.producer_name = "truck-env"
    model.producer_version = __version__
    del model.metadata_props[:]
    for k, v in metadata.items():
        e = model.metadata_props.add()
        e.key, e.value = k, v
    onnx.checker.check_model(model)
    return model.SerializeToString()


def _verify(raw: bytes, predict, dst: Path) -> float:
    """Tract's actions against ``predict``'s on random observations; the largest gap."""
    from truck_env import _core

    onnx_policy = _core.OnnxPolicy.from_bytes(raw, str(dst))
    obs = np.random.default_rng(0).uniform(-2, 2, (4096, 4)).astype(np.float32)
    want = np.asarray(predict(obs), dtype=np.float32).reshape(-1, 1)
    got = onnx_policy.act(obs)
    gap = float(np.max(np.abs(want - got)))
    if not gap <= TOLERANCE:
        raise ValueError(
            f"{dst}: the exported graph acts differently from the model (largest gap {gap:g}, "
            f"allowed {TOLERANCE:g}); not written"
        )
    return gap


def export_onnx(
    src: str | os.PathLike | Any,
    dst: str | os.PathLike,
    *,
    mode: str = "setpoint",
    algo: str | None = None,
    dynamics: str | None = None,
) -> dict[str, str]:
    """Writes ``dst`` (ONNX) from ``src``: an SB3 model zip you trust (SB3 unpickles it),
    a loaded SB3 model, or a ``torch.nn.Module`` on observations ``(n, 4)``. Returns the
    metadata written (plus ``max_gap``, the verification's largest action difference)."""
    import torch

    from truck_env.benchmark.safe_load import check_exportable

    if mode not in ACTION_MODES:
        raise ValueError(f"unknown mode {mode!r}: allowed {', '.join(ACTION_MODES)}")
    dst = Path(dst)
    if not dst.parent.is_dir():
        raise ValueError(f"export: directory not found: {dst.parent} (for {dst})")
    if isinstance(src, torch.nn.Module):
        module, name = src.eval(), "module"

        def predict(obs):
            with torch.no_grad(), one_torch_thread():
                return module(torch.as_tensor(obs)).numpy()

        a = algo or "torch.nn.Module"
    else:
        if isinstance(src, str | os.PathLike):
            model, a = load_sb3_model(str(src), algo)
            name = str(src)
        else:
            model, a, name = src, (algo or type(src).__name__).upper(), type(src).__name__
        a = "PPO" if a == "DAGGER" else a
        check_exportable(model, a, mode, name)
        module = _actor(model.policy, a)

        def predict(obs):
            with one_torch_thread():
                return model.predict(obs, deterministic=True)[0]

        if algo:
            a = algo.upper()
    metadata = {
        "truck_env.action_mode": mode,
        "truck_env.algorithm": a,
        "truck_env.version": __version__,
        "truck_env.normalisation": "none: the env's observations (scaled to [-2, 2]) as input",
    }
    if dynamics is not None:
        metadata["truck_env.dynamics"] = dynamics
    raw = _write(module, dst, metadata)
    gap = _verify(raw, predict, dst)
    with atomic_write(dst, "wb") as f:
        f.write(raw)
    return {**metadata, "max_gap": f"{gap:g}", "source": name}
