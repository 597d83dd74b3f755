"""The ``Policy`` a benchmark runs, and Stable-Baselines3 models as policies: ``load_sb3``
(SB3 unpickles the zip: only for files you trust; ``safe_load.load_safe`` is the path for the
others), ``sb3_policy`` (a model's deterministic ``predict``, on one torch thread:
``one_torch_thread``). ``resolve.resolve_policies`` builds the named ones."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SB3_ALGOS = ("PPO", "SAC", "TD3", "A2C", "DDPG")


@dataclass
class Policy:
    """A controller to evaluate: ``act`` maps observations (n, 4) to actions (n, 1)."""

    name: str
    mode: str
    act: Callable[[np.ndarray], Any]
    kind: str = "callable"
    source: dict[str, Any] = field(default_factory=dict)
    #: Extra env arguments the policy needs (e.g. ``flc_c``, the inner loop of setpoint mode).
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    #: A Rust-side controller that runs whole episodes itself (``run_episodes``, as
    #: ``truck_env.policies.FLCTPolicy`` has): the runner then runs every step in Rust
    #: (``backend="auto"``); ``None`` for policies that act from Python.
    rust: Any = None


@contextlib.contextmanager
def one_torch_thread():
    """Torch on one intra-op thread inside, the caller's count restored after (0.4 us). A
    batched matmul's float32 bits depend on how many threads split it, and so, near a
    decision boundary, does an episode: on one thread an evaluation of a torch policy gives
    the same report whatever the machine's core count or the caller's ``set_num_threads``."""
    import torch

    n = torch.get_num_threads()
    if n != 1:
        torch.set_num_threads(1)
    try:
        yield
    finally:
        if n != 1:
            torch.set_num_threads(n)


def sb3_policy(model: Any, mode: str, name: str, source: dict | None = None) -> Policy:
    """A policy acting with a Stable-Baselines3 model's deterministic ``predict``, on one
    torch thread (``one_torch_thread``)."""

    def act(obs):
        with one_torch_thread():
            return model.predict(obs, deterministic=True)[0]

    return Policy(name, mode, act, "sb3", dict(source or {}))


_NSTEP_LOAD_WARNING = r"`n_steps=\d+` is ignored because a custom `replay_buffer_class`"


def sb3_class(algo: str) -> str:
    """The SB3 class a model trained with ``algo`` loads with: the algorithm itself, but PPO
    for DAgger (``training.distill`` fits a PPO ``MlpPolicy``)."""
    a = algo.upper()
    return "PPO" if a == "DAGGER" else a


def load_sb3_model(path: str, algo: str | None) -> tuple[Any, str]:
    """A saved SB3 model and its algorithm: ``algo`` or the first of PPO, SAC, TD3, A2C,
    DDPG that loads the file. SB3 unpickles the zip's ``data``: only for files you trust
    (``safe_load.load_safe`` is the path for the others)."""
    p = Path(path)
    if not p.is_file():
        if p.exists():  # a FIFO or device would block or never end
            raise ValueError(f"model file {p}: not a regular file")
        raise FileNotFoundError(f"model file not found: {p}")
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise ValueError("--model needs stable-baselines3: pip install 'truck-env[sb3]'") from None
    names = (sb3_class(algo),) if algo else SB3_ALGOS
    errors = []
    for a in names:
        cls = getattr(sb3, a, None)
        if cls is None:
            raise ValueError(f"unknown algorithm {a!r}: allowed {', '.join(SB3_ALGOS)}")
        try:
            with warnings.catch_warnings():
                # SB3 2.9 warns on loading any model trained with n-step returns (the saved
                # buffer class is NStepReplayBuffer, whose saved kwargs do hold n_steps): the
                # returns are set up, so the warning would only mislead.
                warnings.filterwarnings("ignore", message=_NSTEP_LOAD_WARNING, category=UserWarning)
                model = cls.load(str(p), device="cpu")
        except Exception as e:  # noqa: BLE001 - SB3 raises many kinds when the class is wrong
            errors.append(f"{a}: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}")
            continue
        return model, a
    raise ValueError(f"cannot load {p} as {'/'.join(names)} model: {'; '.join(errors)}")


def load_sb3(path: str, algo: str | None, mode: str) -> Policy:
    """The policy of a saved SB3 model; the algorithm is ``algo`` or the first of
    PPO, SAC, TD3, A2C, DDPG that loads the file. Loading runs whatever the zip's pickled
    ``data`` contains: for untrusted files use ``safe_load.load_safe`` (``--safe-load``)."""
    p = Path(path)
    model, a = load_sb3_model(path, algo)
    return sb3_policy(model, mode, f"model:{p.stem}", {"path": str(p), "algo": a})
