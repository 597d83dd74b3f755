"""Type stubs for the Rust extension ``truck_env._core`` (rust_core/src/python/).

Angles are degrees at this boundary; actions are normalised to [-1, 1]. Every error is a
``ValueError`` (``RuntimeError`` for stepping an episode that is not running) carrying the
Rust error's message.
"""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
OBS_DIM: int
MAX_ANGLE_DEG: float
OBS_BOUND: float
#: Outcome names by code (0 is a running episode).
OUTCOMES: tuple[str, ...]
#: Docking tolerance presets: name -> (|x|, |alpha| degrees).
TOLERANCES: dict[str, tuple[float, float]]
#: Reset boxes ("random", "hard"): ((x lo, hi), (y lo, hi), (alpha lo, hi), (beta lo, hi)).
RESET_RANGES: dict[str, tuple[tuple[float, float], ...]]
#: The build of the batch kernel this CPU runs: "avx2" (4 lanes) or "baseline" (SSE2 on x86-64).
BATCH_KERNEL: str
#: The planner's actions are multiples of 1 / PLANNER_ACTION_SCALE (16384): exact in float32.
PLANNER_ACTION_SCALE: float
#: The default size cap of an ONNX policy file, in bytes (64 MiB).
ONNX_MAX_BYTES: int
#: The metadata key of an ONNX policy's action mode ("truck_env.action_mode").
ONNX_MODE_KEY: str

State = tuple[float, float, float, float]
#: A start box: (x, y, alpha, beta), each (lo, hi), degrees.
StartBox = tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]]

def core_seeds(seeds: list[int]) -> npt.NDArray[np.uint64]:
    """For each seed in [0, 2**64), ``gymnasium.utils.seeding.np_random(s)[0].integers(0,
    2**63)``, bit for bit (numpy's SeedSequence and PCG64 in Rust); ``OverflowError`` for a
    seed outside that range."""

def episode_records(
    cases: npt.NDArray[np.float64],
    codes: npt.NDArray[np.uint8],
    steps: npt.NDArray[np.int64],
    final_state: npt.NDArray[np.float64],
    path_length: npt.NDArray[np.float64],
    straight: npt.NDArray[np.float64],
) -> list[dict[str, Any]]:
    """The evaluation runner's episode records (``truck_env.benchmark.runner``), one dict per
    row: case, start, outcome (the name of the code), steps, final, path_length, path_ratio
    (``path_length / straight``, None where straight <= 0), docking_error."""

def step_infos(
    state: npt.NDArray[np.float64],
    steps: npt.NDArray[np.int64],
    time_limit: bool,
    outcome_name: bool = True,
) -> list[dict[str, Any]]:
    """The SB3 adapter's infos of a step or a reset, one fresh dict per row of ``state``
    (``(N, 4)`` degrees): x, y, alpha, beta, steps, outcome ``"running"`` (with
    ``outcome_name``), outcome_code 0, is_success False (a 0-d array) and, with
    ``time_limit``, ``"TimeLimit.truncated": False``; numpy-typed as the single env's."""

class TaskConfig:
    def __init__(
        self,
        *,
        dynamics: str = "paper",
        v: float = 1.0,
        cab_length: float = 2.0,
        trailer_length: float = 8.0,
        tol_x: float = 3.0,
        tol_alpha: float = 10.0,
        max_episode_steps: int = 1000,
        y_max: float = 300.0,
        x_limit: float = 100.0,
        jackknife: float = 90.0,
        reset_x: tuple[float, float] = (-80.0, 80.0),
        reset_y: tuple[float, float] = (100.0, 200.0),
        reset_alpha: tuple[float, float] = (-60.0, 60.0),
        reset_beta: tuple[float, float] = (-30.0, 30.0),
        randomize_v: tuple[float, float] | None = None,
        randomize_cab_length: tuple[float, float] | None = None,
        randomize_trailer_length: tuple[float, float] | None = None,
        obs_noise: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        steer_rate: float | None = None,
    ) -> None:
        """``reset_*``: the start box (the env's ``start``); ``randomize_*``: per-episode
        uniform ranges of the rig (``0 < lo <= hi``, ``v <= cab_length`` for every draw);
        ``obs_noise``: Gaussian sigmas ``(x, y, alpha, beta)`` in state units added to the
        observed state (>= 0); ``steer_rate``: degrees per step (> 0) or None. All validated
        (``ValueError`` naming the field)."""
    @property
    def dynamics(self) -> str: ...
    @property
    def v(self) -> float: ...
    @property
    def cab_length(self) -> float: ...
    @property
    def trailer_length(self) -> float: ...
    @property
    def tol_x(self) -> float: ...
    @property
    def tol_alpha(self) -> float: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def y_max(self) -> float: ...
    @property
    def x_limit(self) -> float: ...
    @property
    def jackknife(self) -> float: ...
    @property
    def start(self) -> list[tuple[float, float]]: ...
    @property
    def randomize_v(self) -> tuple[float, float] | None: ...
    @property
    def randomize_cab_length(self) -> tuple[float, float] | None: ...
    @property
    def randomize_trailer_length(self) -> tuple[float, float] | None: ...
    @property
    def randomized(self) -> bool: ...
    @property
    def obs_noise(self) -> tuple[float, float, float, float]: ...
    @property
    def steer_rate(self) -> float | None: ...

class Episode:
    def __init__(
        self, config: TaskConfig, action_mode: str = "steer", flc_c_fll: str | None = None
    ) -> None: ...
    def seed(self, seed: int) -> None: ...
    def set_record_path(self, on: bool) -> None: ...
    def reset(
        self, state: State | None = None, start: StartBox | None = None
    ) -> npt.NDArray[np.float32]:
        """From ``state``, else drawn from ``start`` (this episode only), else from the
        configured box; not both."""
    def step(self, action: float) -> tuple[npt.NDArray[np.float32], float, bool, bool, str]: ...
    def obs(self) -> npt.NDArray[np.float32]:
        """The observation last returned (noisy with ``obs_noise``)."""
    def params(self) -> tuple[float, float, float]:
        """The current episode's rig ``(v, cab_length, trailer_length)``."""
    @property
    def last_theta(self) -> float:
        """The steering angle applied in the last step, degrees (0 after a reset)."""
    def state(self) -> State: ...
    @property
    def steps(self) -> int: ...
    def info(self, outcome_name: bool, rig: bool) -> dict[str, Any]:
        """``TruckTrailerEnv``'s info of the current step (its ## Info), numpy-typed."""
    @property
    def outcome(self) -> str: ...
    @property
    def action_mode(self) -> str: ...
    def path(self) -> npt.NDArray[np.float64]: ...
    def snapshot(self) -> tuple[Any, ...]: ...
    def restore(self, snap: tuple[Any, ...]) -> None: ...

class Batch:
    def __init__(
        self,
        config: TaskConfig,
        num_envs: int,
        action_mode: str = "steer",
        autoreset_mode: str = "next_step",
        flc_c_fll: str | None = None,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def action_mode(self) -> str: ...
    @property
    def autoreset_mode(self) -> str: ...
    @property
    def config(self) -> TaskConfig: ...
    parallel_threshold: int
    autotune: bool
    kernel: str
    def seed(self, seeds: list[int]) -> None: ...
    def seed_at(self, indices: list[int], seeds: list[int]) -> None: ...
    def reset(
        self,
        obs: npt.NDArray[np.float32],
        state: npt.NDArray[np.float64] | None = None,
        steps: npt.NDArray[np.int64] | None = None,
        *,
        states: npt.NDArray[np.float64] | None = None,
        start: StartBox | None = None,
    ) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.floating[Any]],
        obs: npt.NDArray[np.float32],
        rewards: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        outcomes: npt.NDArray[np.uint8],
        state: npt.NDArray[np.float64] | None = None,
        steps: npt.NDArray[np.int64] | None = None,
        final_obs: npt.NDArray[np.float32] | None = None,
        final_state: npt.NDArray[np.float64] | None = None,
        final_steps: npt.NDArray[np.int64] | None = None,
    ) -> None: ...
    def step_alloc(self, actions: npt.NDArray[np.floating[Any]]) -> tuple[Any, ...]: ...
    def outcome_infos(
        self, codes: npt.NDArray[np.uint8], ended_only: bool = False
    ) -> tuple[npt.NDArray[np.object_], npt.NDArray[np.bool_] | None, npt.NDArray[np.bool_] | None]:
        """``(names, is_success, ended)`` of a step's outcome codes: the names as an object
        array no other code holds (``None`` where the code is 0 with ``ended_only``; without
        it, one of the last two returned, refilled in place, once every other reference to it
        is gone), then fresh bool arrays of code 1 (docked) and of a nonzero code, both
        ``None`` when every code is 0."""
    def states(self) -> npt.NDArray[np.float64]: ...
    def params(self) -> npt.NDArray[np.float64]:
        """Each env's rig in its current episode, (N, 3): v, cab_length, trailer_length."""
    def observe(self, obs: npt.NDArray[np.float32]) -> None: ...
    def steps(self) -> npt.NDArray[np.uint32]: ...
    def outcomes(self) -> npt.NDArray[np.uint8]: ...
    def snapshot(self) -> tuple[Any, ...]: ...
    def restore(self, snap: tuple[Any, ...]) -> None: ...

class Engine:
    @staticmethod
    def from_fll(text: str) -> Engine: ...
    @staticmethod
    def default(which: str) -> Engine: ...
    def to_fll(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def input_ranges(self) -> list[tuple[float, float]]: ...
    @property
    def output_name(self) -> str: ...
    @property
    def output_range(self) -> tuple[float, float]: ...
    @property
    def rules(self) -> list[str]: ...
    def term_points(self) -> list[tuple[str, tuple[float, float], str, list[float]]]: ...
    def with_term_points(self, points: list[list[float]]) -> Engine: ...
    def infer(
        self, inputs: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...
    def firing_strengths(self, inputs: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

class FuzzyPolicy:
    def __init__(
        self, flc_t: Engine, flc_c: Engine, x_limit: float = 100.0, jackknife: float = 90.0
    ) -> None: ...
    def act(self, obs: npt.NDArray[np.float32], output: str) -> npt.NDArray[np.float32]: ...
    def run_episodes(
        self,
        config: TaskConfig,
        cases: npt.NDArray[np.float64],
        action_mode: str,
        output: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
        parallel_threshold: int = 1024,
        seeds: list[int] | None = None,
    ) -> tuple[
        npt.NDArray[np.uint8],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        list[npt.NDArray[np.float64]] | None,
    ]: ...

class OnnxPolicy:
    """An ONNX policy graph (truck_core::onnx, run by tract): observations (n, 4) float32 to
    actions (n, 1) float32, compiled for blocks of ``block_rows`` rows (zero-padded), so an
    observation's action does not depend on its batch. Every refusal (file over
    ``max_bytes``, not ONNX, an unsupported operator, another signature) is a one-line
    ValueError naming the file."""

    def __init__(self, path: str, max_bytes: int = ...) -> None: ...
    @staticmethod
    def from_bytes(data: bytes, name: str = "<bytes>") -> OnnxPolicy: ...
    @property
    def metadata(self) -> dict[str, str]:
        """The model's ``metadata_props``."""
    @property
    def block_rows(self) -> int: ...
    def act(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Actions (n, 1) for observations (n, 4); the GIL released."""
    def run_episodes(
        self,
        config: TaskConfig,
        cases: npt.NDArray[np.float64],
        action_mode: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
        parallel_threshold: int = 1024,
        seeds: list[int] | None = None,
    ) -> tuple[
        npt.NDArray[np.uint8],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        list[npt.NDArray[np.float64]] | None,
    ]:
        """Whole fused episodes, as ``FuzzyPolicy.run_episodes`` (the same tuple)."""

class Planner:
    """The reference planner (truck_core::planner) for one task and action mode
    ("steer" or "setpoint")."""

    def __init__(
        self,
        config: TaskConfig,
        action_mode: str = "steer",
        flc_c_fll: str | None = None,
        seed: int = 0,
        budget: int = 20000,
    ) -> None: ...
    def plan(
        self, state: State, max_steps: int | None = None
    ) -> tuple[npt.NDArray[np.float64], str, float, int]: ...
    def plan_many(
        self, states: npt.NDArray[np.float64], max_steps: int | None = None
    ) -> list[tuple[npt.NDArray[np.float64], str, float, int]]: ...
    def act(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]: ...
    def coach(
        self,
        obs: npt.NDArray[np.float32],
        near: npt.NDArray[np.float32],
        min_margin: float = 0.0,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
        """Coached labels: per row of ``obs`` (n, 4), the first action (n, 1) of the docking
        law (margin at least ``min_margin``) nearest the learner's ``near`` (n, 1), else of a
        full plan; and whether each row was coached, (n,)."""
    def run_episodes(
        self,
        config: TaskConfig,
        cases: npt.NDArray[np.float64],
        action_mode: str,
        flc_c_fll: str | None = None,
        record_paths: bool = False,
        parallel_threshold: int = 1024,
        seeds: list[int] | None = None,
    ) -> tuple[
        npt.NDArray[np.uint8],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        list[npt.NDArray[np.float64]] | None,
    ]: ...
    def prove_infeasible(
        self,
        state: State,
        depth: int = 8,
        nodes: int = 200000,
        table: tuple[int, float, float, float] | None = None,
    ) -> str | None: ...
    def check_infeasible(
        self, state: State, proof: str, table: tuple[int, float, float, float] | None = None
    ) -> bool: ...
    def reset(self) -> None: ...
    @property
    def searches(self) -> int: ...
    @property
    def action_mode(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def budget(self) -> int: ...
    @property
    def n_laws(self) -> int: ...
