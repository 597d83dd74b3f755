"""The ``Policy`` a benchmark runs, and the named policies ``truck-env eval`` knows.

Policies (``resolve_policies``):

- ``fuzzy``: the paper's whole system, FLC_T as a ``setpoint`` policy (``FLCTPolicy``) closed
  by the env's FLC_C (a user FLC_C, ``fll_c``, becomes the env's inner loop).
- ``fuzzy-tuned``: the same with the ``tuned`` preset pair (``truck-env tune``).
- ``flc-t``: FLC_T alone (``FLCTPolicy`` in ``hitch`` mode, the paper's "FLC_T alone" run).
- ``planner``: the reference planner (``PlannerPolicy``) in ``steer`` mode;
  ``planner-setpoint`` the same in ``setpoint`` mode (the cascade's action space, through the
  env's FLC_C). It plans on the task ``task`` names (``dynamics``, ``tolerance``,
  ``tol_x``, ``tol_alpha``, ``max_steps``), so it is built for one dynamics.
- ``module:function``: any callable on batched observations ``(n, 4)`` returning actions
  ``(n, 1)`` (or ``(n,)``), in action mode ``mode``; an object with SB3's ``predict`` works.
- a ``.onnx`` path (``--model`` or ``--policy``): an ONNX policy graph (observations
  ``(n, 4)`` float32 to actions ``(n, 1)``), run in Rust by ``truck_env.onnx.OnnxPolicy``
  without PyTorch; its mode from its metadata or ``mode``. Loading runs no code.
- a ``.zip`` path (``--model``): a Stable-Baselines3 model, ``predict(obs,
  deterministic=True)``; the algorithm is ``algo`` or the first of PPO, SAC, TD3, A2C, DDPG
  that loads the file. SB3 unpickles the zip: loading runs whatever it contains. With
  ``safe_load`` (``--safe-load``) it is read by ``safe_load.load_safe`` instead, weights
  only, nothing unpickled: the path for untrusted models.

The fuzzy three (``fuzzy``, ``fuzzy-tuned``, ``flc-t``), the planner and ONNX policies carry
their controller as ``Policy.rust``, so the runner runs their whole episodes in Rust
(``FLCTPolicy.run_episodes``, ``PlannerPolicy.run_episodes``, ``OnnxPolicy.run_episodes``);
the others act from Python each
step.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from truck_env.benchmark.models import (
    SB3_ALGOS,
    Policy,
    load_sb3,
    load_sb3_model,
    one_torch_thread,
    sb3_class,
    sb3_policy,
)
from truck_env.benchmark.safe_load import load_safe
from truck_env.config import ACTION_MODES
from truck_env.fuzzy import FuzzyController
from truck_env.policies import FLCTPolicy, PlannerPolicy

__all__ = [
    "PLANNER_MODES",
    "SB3_ALGOS",
    "Policy",
    "load_sb3",
    "load_sb3_model",
    "one_torch_thread",
    "planner_policy",
    "resolve_policies",
    "sb3_class",
    "sb3_policy",
]


def _fuzzy_policy(name: str, fll_t, fll_c) -> Policy:
    source = {"fll_t": str(fll_t) if fll_t else None, "fll_c": str(fll_c) if fll_c else None}
    if name == "fuzzy":
        # The paper's whole system: FLC_T as the setpoint policy, FLC_C inside the env.
        p = FLCTPolicy(fll_t, fll_c)
        env = {} if fll_c is None else {"flc_c": p.flc_c}
        return Policy(name, "setpoint", p, "fuzzy", source, env, rust=p)
    p = FLCTPolicy(fll_t)
    return Policy(name, "hitch", p, "fuzzy", source, rust=p)


PLANNER_MODES = ("steer", "setpoint")


def planner_policy(mode: str = "steer", task: dict[str, Any] | None = None) -> Policy:
    """The ``planner`` row: ``PlannerPolicy`` for ``task`` (keys ``dynamics``, ``tolerance``,
    ``tol_x``, ``tol_alpha``, ``max_steps``, ``seed``, ``budget``; all optional)."""
    if mode not in PLANNER_MODES:
        raise ValueError(f"the planner runs in mode steer or setpoint, not {mode!r}")
    t = dict(task or {})
    unknown = set(t) - {
        "dynamics",
        "tolerance",
        "tol_x",
        "tol_alpha",
        "max_steps",
        "seed",
        "budget",
    }
    if unknown:
        raise ValueError(f"unknown planner settings: {', '.join(sorted(unknown))}")
    p = PlannerPolicy(
        mode,
        dynamics=t.get("dynamics", "paper"),
        tolerance=t.get("tolerance", "standard"),
        tol_x=t.get("tol_x"),
        tol_alpha=t.get("tol_alpha"),
        max_episode_steps=t.get("max_steps"),
        seed=t.get("seed", 0),
        budget=t.get("budget", 20000),
    )
    source = {
        "dynamics": t.get("dynamics", "paper"),
        "seed": t.get("seed", 0),
        "budget": t.get("budget", 20000),
    }
    name = "planner" if mode == "steer" else f"planner-{mode}"
    return Policy(name, mode, p, "planner", source, rust=p)


def load_onnx(path: str, mode: str | None) -> Policy:
    """The policy of an ONNX file (``truck_env.onnx.OnnxPolicy``): its whole episodes run in
    Rust (``Policy.rust``), nothing of PyTorch imported. The mode is the model's metadata's,
    or ``mode`` (a contradiction is refused), or ``setpoint``."""
    from truck_env.onnx import OnnxPolicy

    p = OnnxPolicy(path, mode)
    source = {"path": str(path), "format": "onnx"}
    for key in ("algorithm", "dynamics", "version"):
        if f"truck_env.{key}" in p.metadata:
            source[key] = p.metadata[f"truck_env.{key}"]
    return Policy(f"model:{Path(path).stem}", p.mode, p, "onnx", source, rust=p)


def _load_callable(spec: str, mode: str) -> Policy:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"bad policy {spec!r}: expected module:function")
    added = False
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
        added = True
    try:
        module = importlib.import_module(module_name)
    except Exception as e:  # noqa: BLE001 - any import failure is the user's module
        raise ValueError(f"cannot import module {module_name!r} for policy {spec!r}: {e}") from None
    finally:
        if added:
            sys.path.remove(os.getcwd())
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"module {module_name!r} has no attribute {attr!r} (policy {spec!r})")
        obj = getattr(obj, part)
    if hasattr(obj, "predict") and callable(obj.predict):

        def act(obs, _o=obj):
            return _o.predict(obs, deterministic=True)[0]

    elif callable(obj):
        act = obj
    else:
        raise ValueError(f"policy {spec!r} is not callable")
    return Policy(spec, mode, act, "callable", {"spec": spec})


def resolve_policies(
    policies: Sequence[str] = ("fuzzy",),
    *,
    models: Sequence[str] = (),
    compare_with: Sequence[str] = (),
    fll_t: str | None = None,
    fll_c: str | None = None,
    algo: str | None = None,
    mode: str | None = "setpoint",
    safe_load: bool = False,
    net_arch: list[int] | None = None,
    activation: str | None = None,
    task: dict[str, Any] | None = None,
) -> list[Policy]:
    """Builds the policies in report order: ``compare_with`` (shipped controllers), then
    ``policies`` (``--fll-t/--fll-c`` apply to fuzzy and flc-t here), then ``models``.
    With ``safe_load``, every model ``.zip`` is read by ``safe_load.load_safe`` (weights
    only, architecture from its manifest, ``algo``, ``net_arch``, ``activation`` and an
    explicit ``mode``); ``mode=None`` means the default, ``setpoint`` (or a safe archive's).
    ``task`` is the task the ``planner`` plans on (see ``planner_policy``)."""
    if mode is not None and mode not in ACTION_MODES:
        raise ValueError(f"unknown mode {mode!r}: allowed {', '.join(ACTION_MODES)}")
    out: list[Policy] = []

    def model(path: str) -> Policy:
        if path.endswith(".onnx"):
            # Data, not code: loading is safe whatever --safe-load says.
            return load_onnx(path, mode)
        if safe_load:
            return load_safe(path, algo=algo, net_arch=net_arch, activation=activation, mode=mode)
        return load_sb3(path, algo, mode or "setpoint")

    def named(name: str, user: bool) -> Policy:
        if name == "fuzzy-tuned":
            p = _fuzzy_policy(
                "fuzzy",
                FuzzyController.default("flc_t", "tuned"),
                FuzzyController.default("flc_c", "tuned"),
            )
            p.name, p.source = name, {"preset": "tuned"}
            return p
        if name in ("fuzzy", "flc-t"):
            t, c = (fll_t, fll_c) if user else (None, None)
            p = _fuzzy_policy(name, t, c if name == "fuzzy" else None)
            if user and (t or (c and name == "fuzzy")):
                tag = ",".join(Path(s).stem for s in (t, c) if s)
                p.name = f"{name}[{tag}]"
            return p
        if name in ("planner", "planner-setpoint"):
            return planner_policy("steer" if name == "planner" else "setpoint", task)
        if ":" in name:
            return _load_callable(name, mode or "setpoint")
        if name.endswith((".zip", ".onnx")):
            return model(name)
        raise ValueError(
            f"unknown policy {name!r}: allowed fuzzy, fuzzy-tuned, flc-t, planner, "
            "planner-setpoint, module:function, a model .zip or an ONNX policy .onnx"
        )

    for name in compare_with:
        out.append(named(name, user=False))
    for name in policies:
        out.append(named(name, user=True))
    for path in models:
        out.append(model(path))
    seen: dict[str, int] = {}
    for p in out:
        if p.name in seen:
            seen[p.name] += 1
            p.name = f"{p.name}#{seen[p.name]}"
        else:
            seen[p.name] = 1
    return out
