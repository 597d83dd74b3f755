"""Loading a Stable-Baselines3 policy without unpickling anything (``--safe-load``), and
writing the archive it reads (``truck-env export-safe``).

An SB3 model zip's ``data`` entry is deserialised with cloudpickle, so ``PPO.load`` (plain
``--model``) runs whatever code the file carries. ``load_safe`` reads only:

- ``policy.pth``: the policy's ``state_dict``, read with ``torch.load(...,
  weights_only=True)`` (tensors and plain containers; a pickled object is refused);
- ``manifest.json`` (optional, plain JSON): ``{"format": "truck-env/safe-model/1", "algo":
  "PPO", "mode": "setpoint", "net_arch": [64, 64], "activation": "tanh"}`` (``n_critics`` for
  SAC, TD3 and DDPG; ``clip_mean`` for SAC);
- SB3's plain-text ``_stable_baselines3_version`` and ``system_info.txt`` (ignored).

Any other entry (SB3's ``data``, ``pytorch_variables.pth``, ``policy.optimizer.pth``, ...) is
refused before anything is read. The policy is built fresh: ``ActorCriticPolicy`` (PPO, A2C),
``SACPolicy`` (SAC) or ``TD3Policy`` (TD3, DDPG) over the env's spaces (observations
``Box(-2, 2, (4,))``, actions ``Box(-1, 1, (1,))``), with the declared ``net_arch`` and an
activation from ``ACTIVATIONS``, and the weights go in with ``load_state_dict(strict=True)``.
Without a manifest, the algorithm must be given (``--algo``); ``net_arch`` and the activation
default to SB3's for that algorithm. A flag that contradicts the manifest is refused.

Every refusal is a ``ValueError`` of one line naming the archive.
"""

from __future__ import annotations

import io
import json
import os
import re
import stat
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from truck_env.benchmark.models import Policy, load_sb3_model, one_torch_thread
from truck_env.config import ACTION_MODES
from truck_env.env import TruckTrailerEnv
from truck_env.fileio import MAX_DEPTH, atomic_write, check_depth

FORMAT = "truck-env/safe-model/1"
SAFE_ALGOS = ("PPO", "A2C", "SAC", "TD3", "DDPG")
#: Activation functions by name (``torch.nn`` classes).
ACTIVATIONS = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "elu": "ELU",
    "leaky_relu": "LeakyReLU",
    "gelu": "GELU",
    "silu": "SiLU",
    "sigmoid": "Sigmoid",
}
#: The entries a safe archive may hold; the last two are SB3's plain-text notes, not read.
ALLOWED = ("policy.pth", "manifest.json", "_stable_baselines3_version", "system_info.txt")
# SB3's defaults for each algorithm's MlpPolicy.
_DEFAULTS = {
    "PPO": ([64, 64], "tanh"),
    "A2C": ([64, 64], "tanh"),
    "SAC": ([256, 256], "relu"),
    "TD3": ([400, 300], "relu"),
    "DDPG": ([400, 300], "relu"),
}
_N_CRITICS = {"SAC": 2, "TD3": 2, "DDPG": 1}
_MANIFEST_KEYS = {"format", "algo", "mode", "net_arch", "activation", "n_critics", "clip_mean"}
_MAX_BYTES = 256 * 2**20
#: manifest.json larger than this is refused before it is read.
_MAX_MANIFEST_BYTES = 64 * 2**10
#: Declared architectures are capped before anything is built: each hidden layer at most
#: ``MAX_LAYER`` units, at most ``MAX_LAYERS`` hidden layers and ``MAX_CRITICS`` critics, and
#: at most ``MAX_PARAMS`` weights in all (64 MiB of float32; SB3's defaults have < 300,000).
MAX_LAYER, MAX_LAYERS, MAX_CRITICS, MAX_PARAMS = 4096, 16, 16, 2**24
_EXPORT_HINT = (
    "export a safe archive from a model you trust with `truck-env export-safe IN.zip OUT.zip`"
)


def parse_net_arch(text: str) -> list[int]:
    """``"64,64"`` -> ``[64, 64]`` (the ``--net-arch`` flag)."""
    try:
        layers = [int(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"invalid --net-arch {text!r}: expected sizes like 64,64") from None
    if not layers or any(v < 1 for v in layers):
        raise ValueError(f"invalid --net-arch {text!r}: expected sizes like 64,64")
    if len(layers) > MAX_LAYERS or max(layers) > MAX_LAYER:
        raise ValueError(
            f"invalid --net-arch {text!r}: allowed at most {MAX_LAYERS} layers of at most "
            f"{MAX_LAYER} units"
        )
    return layers


def _check_net_arch(v: Any, algo: str, where: str) -> list[int] | dict[str, list[int]]:
    def sizes(x):
        return isinstance(x, list) and all(
            isinstance(i, int) and not isinstance(i, bool) and i >= 1 for i in x
        )

    heads = ("pi", "vf") if algo in ("PPO", "A2C") else ("pi", "qf")
    out: list[int] | dict[str, list[int]] | None = None
    if sizes(v):
        out = list(v)
    elif isinstance(v, dict) and set(v) == set(heads) and all(sizes(x) for x in v.values()):
        out = {k: list(v[k]) for k in heads}
    if out is not None:
        for layers in out.values() if isinstance(out, dict) else (out,):
            if len(layers) > MAX_LAYERS or max(layers, default=0) > MAX_LAYER:
                raise ValueError(
                    f"{where}: net_arch {v!r} for {algo}: allowed at most {MAX_LAYERS} layers "
                    f"of at most {MAX_LAYER} units"
                )
        return out
    raise ValueError(
        f"{where}: invalid net_arch {v!r} for {algo}: allowed a list of layer sizes or "
        f"{{{heads[0]!r}: [...], {heads[1]!r}: [...]}}"
    )


def _refuse(path: Path, why: str) -> ValueError:
    return ValueError(f"{path}: refused under --safe-load: {why}")


def read_safe_archive(path: str | os.PathLike) -> tuple[dict[str, Any] | None, bytes]:
    """The manifest (or None) and the raw ``policy.pth`` of a safe archive; refuses any
    archive holding an entry outside ``ALLOWED``, before reading anything."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise FileNotFoundError(f"model file not found: {p}") from None
    except OSError as e:
        raise _refuse(p, f"cannot read it ({e.strerror or e})") from None
    if not stat.S_ISREG(st.st_mode):
        raise _refuse(p, "not a regular file")
    if st.st_size > _MAX_BYTES:
        raise _refuse(p, f"{st.st_size} bytes (limit {_MAX_BYTES})")
    try:
        z = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, OSError) as e:
        raise _refuse(p, f"not a zip archive ({e})") from None
    with z:
        infos = z.infolist()
        names = [i.filename for i in infos]
        other = sorted({n for n in names if n not in ALLOWED})
        if other:
            extra = ""
            if "data" in other:
                extra = " (an SB3 model zip: its 'data' entry is cloudpickle)"
            raise _refuse(
                p,
                f"it holds {', '.join(repr(n) for n in other)}, which loading would have to "
                f"deserialize{extra}; a safe archive holds only policy.pth and manifest.json; "
                + _EXPORT_HINT,
            )
        if len(set(names)) != len(names):
            raise _refuse(p, "duplicate entries")
        if "policy.pth" not in names:
            raise _refuse(p, "no policy.pth (the policy's weights)")
        for i in infos:
            if i.file_size > _MAX_BYTES:
                raise _refuse(p, f"{i.filename} is {i.file_size} bytes (limit {_MAX_BYTES})")
            if i.filename == "manifest.json" and i.file_size > _MAX_MANIFEST_BYTES:
                raise _refuse(
                    p, f"manifest.json is {i.file_size} bytes (limit {_MAX_MANIFEST_BYTES})"
                )
        try:
            weights = z.read("policy.pth")
            manifest_raw = z.read("manifest.json") if "manifest.json" in names else None
        except (zipfile.BadZipFile, OSError, EOFError) as e:
            raise _refuse(p, f"corrupt archive ({e})") from None
    manifest = None
    if manifest_raw is not None:
        try:
            manifest = check_depth(json.loads(manifest_raw.decode("utf-8")), "manifest.json")
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise _refuse(p, f"manifest.json is not JSON ({e})") from None
        except (RecursionError, ValueError):
            raise _refuse(p, f"manifest.json is nested deeper than {MAX_DEPTH} levels") from None
        if not isinstance(manifest, dict):
            raise _refuse(p, "manifest.json is not a JSON object")
        unknown = sorted(set(manifest) - _MANIFEST_KEYS)
        if unknown:
            raise _refuse(p, f"manifest.json has unknown keys {unknown}")
        if manifest.get("format") != FORMAT:
            got = manifest.get("format")
            raise _refuse(p, f"manifest.json format {got!r}, expected {FORMAT!r}")
    return manifest, weights


def _declared(p: Path, manifest, algo, net_arch, activation, mode) -> dict[str, Any]:
    """The architecture: the manifest's, flags filling what it lacks; a contradiction is
    refused."""
    m = dict(manifest or {})
    where = f"{p}: manifest.json" if manifest else str(p)
    flags = {"algo": algo.upper() if algo else None, "net_arch": net_arch,
             "activation": activation, "mode": mode}  # fmt: skip
    for k, v in flags.items():
        if v is None:
            continue
        if k in m and m[k] != v:
            raise _refuse(p, f"--{k.replace('_', '-')} {v} contradicts manifest.json's {k} {m[k]}")
        m[k] = v
    a = m.get("algo")
    if a is None:
        raise _refuse(p, "no manifest.json: declare the algorithm with --algo")
    if a not in SAFE_ALGOS:
        raise _refuse(p, f"unknown algo {a!r}: allowed {', '.join(SAFE_ALGOS)}")
    arch, act = _DEFAULTS[a]
    m.setdefault("net_arch", arch)
    m.setdefault("activation", act)
    m.setdefault("mode", "setpoint")
    if m["activation"] not in ACTIVATIONS:
        raise _refuse(
            p, f"unknown activation {m['activation']!r}: allowed {', '.join(ACTIVATIONS)}"
        )
    if m["mode"] not in ACTION_MODES:
        raise _refuse(p, f"unknown mode {m['mode']!r}: allowed {', '.join(ACTION_MODES)}")
    try:
        m["net_arch"] = _check_net_arch(m["net_arch"], a, where)
    except ValueError as e:
        raise _refuse(p, str(e).removeprefix(f"{where}: ")) from None
    if a in _N_CRITICS:
        n = m.setdefault("n_critics", _N_CRITICS[a])
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_CRITICS:
            raise _refuse(p, f"invalid n_critics {n!r}: allowed an integer in [1, {MAX_CRITICS}]")
    elif "n_critics" in m:
        raise _refuse(p, f"n_critics is not a {a} setting")
    if a == "SAC":
        c = m.setdefault("clip_mean", 2.0)
        if not isinstance(c, int | float) or isinstance(c, bool) or not c > 0:
            raise _refuse(p, f"invalid clip_mean {c!r}: allowed a number > 0")
    elif "clip_mean" in m:
        raise _refuse(p, f"clip_mean is not a {a} setting")
    params = _weights(m["net_arch"], m.get("n_critics", 1))
    if params > MAX_PARAMS:
        raise _refuse(p, f"net_arch {m['net_arch']} declares {params} weights (limit {MAX_PARAMS})")
    m["algo"] = a
    m["format"] = FORMAT
    return m


def _weights(net_arch: list[int] | dict[str, list[int]], critics: int) -> int:
    """About how many weights a declared policy has (4 observations, 1 action): the actor's
    and each critic's layers, an upper estimate without building anything."""
    pi, vf = (
        (net_arch["pi"], net_arch.get("vf", net_arch.get("qf")))
        if isinstance(net_arch, dict)
        else (net_arch, net_arch)
    )

    def mlp(sizes: list[int], n_in: int) -> int:
        dims = [n_in, *sizes, 1]
        return sum((a + 1) * b for a, b in zip(dims, dims[1:], strict=False))

    return 2 * mlp(pi, 4) + critics * mlp(vf, 5)


def _check_inner_zip(p: Path, raw: bytes) -> None:
    """``policy.pth`` is itself a zip (torch's format): every entry must be stored, not
    compressed (torch never compresses), with its declared size its stored size, so nothing
    inflates beyond the bytes at hand; checked before torch reads a byte."""
    if not zipfile.is_zipfile(io.BytesIO(raw)):
        return  # torch's legacy format: tensors are stored raw, bounded by len(raw)
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as inner:
            infos = inner.infolist()
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise _refuse(p, f"policy.pth is a corrupt zip ({e})") from None
    total = 0
    for i in infos:
        if i.compress_type != zipfile.ZIP_STORED or i.file_size != i.compress_size:
            raise _refuse(
                p,
                f"policy.pth entry {i.filename!r} is compressed ({i.compress_size} bytes "
                f"declaring {i.file_size}); torch writes stored entries only",
            )
        total += i.file_size
    if total > len(raw):
        raise _refuse(p, f"policy.pth declares {total} bytes in {len(raw)}")


def build_policy(decl: dict[str, Any]):
    """A fresh SB3 policy of the declared architecture over the env's spaces (CPU, eval
    mode)."""
    import torch.nn as nn

    env = TruckTrailerEnv(action_mode=decl["mode"])
    obs_space, act_space = env.observation_space, env.action_space
    env.close()
    kw: dict[str, Any] = {
        "net_arch": decl["net_arch"],
        "activation_fn": getattr(nn, ACTIVATIONS[decl["activation"]]),
    }
    algo = decl["algo"]
    if algo in ("PPO", "A2C"):
        from stable_baselines3.common.policies import ActorCriticPolicy as cls
    elif algo == "SAC":
        from stable_baselines3.sac.policies import SACPolicy as cls

        kw.update(n_critics=decl["n_critics"], clip_mean=float(decl["clip_mean"]))
    else:
        from stable_baselines3.td3.policies import TD3Policy as cls

        kw.update(n_critics=decl["n_critics"])
    policy = cls(obs_space, act_space, lambda _: 0.0, **kw)
    policy.set_training_mode(False)
    return policy


def _unpickle_message(e: Exception) -> str:
    m = re.search(r"(Unsupported [^\n.]*)", str(e))
    if m:
        return m.group(1).strip()
    first = str(e).strip().splitlines()
    return f"{type(e).__name__}: {first[0] if first else ''}"


def load_weights(p: Path, raw: bytes) -> dict[str, Any]:
    """``torch.load(weights_only=True)`` of ``policy.pth``: a dict of tensors, or refused."""
    import torch

    _check_inner_zip(p, raw)
    try:
        state = torch.load(io.BytesIO(raw), weights_only=True, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - torch raises many kinds on a bad file
        # pickle.UnpicklingError for anything but tensors and plain containers.
        raise _refuse(
            p,
            "policy.pth is not plain weights: torch.load(weights_only=True) refused it "
            f"({_unpickle_message(e)})",
        ) from None
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise _refuse(p, "policy.pth is not a state_dict (a dict of named tensors)")
    return state


def load_safe(
    path: str | os.PathLike,
    *,
    algo: str | None = None,
    net_arch: list[int] | None = None,
    activation: str | None = None,
    mode: str | None = None,
) -> Policy:
    """The policy of a safe archive (see the module docstring); never unpickles."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        raise ValueError(
            "--safe-load needs stable-baselines3: pip install 'truck-env[sb3]'"
        ) from None
    p = Path(path)
    manifest, raw = read_safe_archive(p)
    decl = _declared(p, manifest, algo, net_arch, activation, mode)
    state = load_weights(p, raw)
    policy = build_policy(decl)
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        detail = " ".join(line.strip() for line in first[1:3]) if len(first) > 1 else first[0]
        raise _refuse(
            p,
            f"policy.pth does not fit the declared {decl['algo']} net_arch {decl['net_arch']} "
            f"({decl['activation']}): {detail}",
        ) from None

    def act(obs):
        with one_torch_thread():
            return policy.predict(np.asarray(obs, dtype=np.float32), deterministic=True)[0]

    source = {"path": str(p), "algo": decl["algo"], "safe_load": True,
              "net_arch": decl["net_arch"], "activation": decl["activation"]}  # fmt: skip
    return Policy(f"model:{p.stem}", decl["mode"], act, "sb3", source)


def _activation_name(cls) -> str:
    for name, attr in ACTIVATIONS.items():
        if cls.__name__ == attr and cls.__module__.startswith("torch.nn"):
            return name
    raise ValueError(
        f"activation {cls.__module__}.{cls.__name__} is not one of {', '.join(ACTIVATIONS)}"
    )


def check_exportable(model: Any, algo: str, mode: str, src: str) -> None:
    """Refuses (``ValueError`` naming ``src``) an SB3 model that ``export_safe`` and
    ``export.export_onnx`` cannot rebuild: another algorithm than ``SAFE_ALGOS``, spaces
    other than the env's in ``mode``, ``use_sde``, a custom features extractor."""
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor

    if algo not in SAFE_ALGOS:
        raise ValueError(f"{src}: cannot export {algo}: allowed {', '.join(SAFE_ALGOS)}")
    policy = model.policy
    env = TruckTrailerEnv(action_mode=mode)
    if model.observation_space != env.observation_space or model.action_space != env.action_space:
        raise ValueError(
            f"{src}: the model's spaces {model.observation_space}, {model.action_space} are not "
            f"the env's {env.observation_space}, {env.action_space}"
        )
    env.close()
    actor = getattr(policy, "actor", None)
    if getattr(policy, "use_sde", False) or getattr(actor, "use_sde", False):
        raise ValueError(f"{src}: cannot export a policy with use_sde=True")
    extractors = [m for m in policy.modules() if isinstance(m, BaseFeaturesExtractor)]
    if not all(type(m) is FlattenExtractor for m in extractors):
        raise ValueError(f"{src}: cannot export a policy with a custom features extractor")


def export_safe(
    src: str | os.PathLike, dst: str | os.PathLike, *, mode: str = "setpoint",
    algo: str | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Loads a model you trust with SB3 (which unpickles it) and writes the safe archive:
    ``policy.pth`` (the policy's ``state_dict``) and ``manifest.json``. Checks first that the
    safe archive rebuilds the same policy (same actions on random observations). Returns the
    manifest."""
    import torch

    if mode not in ACTION_MODES:
        raise ValueError(f"unknown mode {mode!r}: allowed {', '.join(ACTION_MODES)}")
    src, dst = Path(src), Path(dst)
    if not dst.parent.is_dir():
        raise ValueError(f"export-safe: directory not found: {dst.parent} (for {dst})")
    model, a = load_sb3_model(str(src), algo)
    check_exportable(model, a, mode, str(src))
    policy = model.policy
    if not type(policy).__module__.startswith("stable_baselines3."):
        raise ValueError(
            f"{src}: cannot export-safe the custom policy class {type(policy).__qualname__}: "
            "the safe archive rebuilds SB3's stock policies only (truck-env export writes ONNX)"
        )
    decl = {"mode": mode, "algo": a}
    decl["net_arch"] = _check_net_arch(policy.net_arch, a, str(src))
    decl["activation"] = _activation_name(policy.activation_fn)
    if a in _N_CRITICS:
        decl["n_critics"] = int(policy.critic_kwargs["n_critics"])
    if a == "SAC":
        decl["clip_mean"] = float(policy.actor_kwargs["clip_mean"])
    manifest = {"format": FORMAT, **decl}
    buf = io.BytesIO()
    torch.save(policy.state_dict(), buf)
    raw = buf.getvalue()
    # The archive must rebuild this very policy: same weights, same actions.
    rebuilt = build_policy(_declared(dst, manifest, None, None, None, None))
    rebuilt.load_state_dict(load_weights(dst, raw), strict=True)
    obs = np.random.default_rng(0).uniform(-2, 2, (64, 4)).astype(np.float32)
    want = model.predict(obs, deterministic=True)[0]
    got = rebuilt.predict(obs, deterministic=True)[0]
    if not np.array_equal(want, got):
        raise ValueError(f"{src}: the rebuilt policy acts differently; cannot export it safely")
    with atomic_write(dst, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("manifest.json", json.dumps(manifest, indent=1) + "\n")
        z.writestr("policy.pth", raw)
    return manifest
