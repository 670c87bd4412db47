from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

def delta_fk(
    a: ArrayLike, base_radius: float, ee_radius: float, link_length: float, stroke: float = ...
) -> NDArray[np.float64]: ...
def delta_ik(
    p: ArrayLike, base_radius: float, ee_radius: float, link_length: float, stroke: float = ...
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]: ...
def delta_jacobian(
    a: ArrayLike, base_radius: float, ee_radius: float, link_length: float, stroke: float = ...
) -> NDArray[np.float64]: ...

class HandSpec:
    """A DeltaHand: 1 to 6 soft Delta fingers on a palm, their geometry, fingertips, mount and
    the coupling of actuators to legs (shared actuators are hardware synergies). Build one
    with `HandSpec.preset(name)` or `HandSpec.from_toml(...)`; it is immutable and validated
    (a bad spec raises `ConfigError` naming each field)."""
    @staticmethod
    def preset(name: str) -> HandSpec:
        """A preset by name; `HandSpec.presets()` lists them."""
    @staticmethod
    def presets() -> list[str]:
        """The preset names (`paper-12`, `paper-9`, `paper-5`, ...)."""
    @staticmethod
    def from_toml(source: str | PathLike[str]) -> HandSpec:
        """From the path of a TOML file (str or os.PathLike: a regular file of at most 64 kB),
        or, for compatibility, TOML text: a str that contains a newline. A str without
        one is always a path (`HandSpec.from_toml_str` takes text)."""
    @staticmethod
    def from_toml_str(text: str) -> HandSpec:
        """From TOML text (never read as a path; at most 64 kB)."""
    def to_toml(self) -> str:
        """The spec as TOML text (`HandSpec.from_toml` reads it back)."""
    def to_mjcf(self, base: str = ...) -> str:
        """The hand as MJCF text; `base` is "fixed" (welded at the mount pose) or "free"."""
    def to_urdf(self, base: str = ...) -> str:
        """The hand as URDF text (the kinematic tree); `urdf_loops` gives its sidecar."""
    def urdf_loops(self, base: str = ...) -> str:
        """The JSON sidecar of `to_urdf(base)`: loop closures, couplings, mount, tips."""
    @property
    def name(self) -> str:
        """The spec's name."""
    @property
    def num_fingers(self) -> int:
        """Fingers, N (1 to 6)."""
    @property
    def num_actuators(self) -> int:
        """Actuators, m (each finger has 3 legs; shared actuators drive several legs)."""
    @property
    def coupling(self) -> NDArray[np.float64]:
        """`C`, (3N, m): leg `3k + i` of finger k is driven by the actuator with a 1."""
    @property
    def projection(self) -> NDArray[np.float64]:
        """`P = (C^T C)^-1 C^T`, (m, 3N)."""
    @property
    def actuator_stroke(self) -> NDArray[np.float64]:
        """Upper travel of each actuator, (m,), m."""
    @property
    def tip(self) -> dict[str, Any]:
        """Fingertip sphere radius (m) and offset from the platform in the finger frame."""
    @property
    def mount(self) -> dict[str, list[float]]:
        """Where the hand is mounted: `position` (m) and `rpy` (rad) of the hand frame in the world."""
    @property
    def topology(self) -> list[tuple[int, int, int]]:
        """Actuator index of each leg, (N, 3)."""
    @property
    def finger_angles(self) -> list[float]:
        """Finger base angles around the palm, (N,), rad."""
    def finger_frames(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Finger base centres (N, 3) and rotations (N, 3, 3) of the finger frames in the
        hand frame."""
    def geometry(self, finger: int) -> dict[str, float]:
        """Geometry of finger k as a dict of lengths (m)."""
    def fk(self, actuators: ArrayLike, with_tip: bool = ...) -> NDArray[np.float64]:
        """Hand FK: actuators (..., m) in m -> platform centres (..., N, 3) in the hand
        frame; `with_tip=True` returns the contact-tip centres instead."""
    def ik(self, tips: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Hand IK: platform targets (..., N, 3) in the hand frame -> actuators (..., m),
        clamped to the stroke, and per-finger reachability (..., N)."""
    def workspace(self, resolution: int = ...) -> dict[str, NDArray[np.float64]]:
        """Sampled fingertip workspace: a dict with `points` (N, r^3, 3), `finger_min`,
        `finger_max` (N, 3), `hand_min`, `hand_max` (3,) and `direction_extents` (N,)
        (the whole hand's extent along each finger's layout direction), all in m."""

class Synergy:
    """A software synergy: a low-dimensional latent `z` in [-1, 1]^k mapped to fingertip
    targets and, through hand IK and the projection `P`, to actuator commands. Named ones
    (`Synergy.names()`: `circle`, `square`, ...) or linear (`Synergy.linear`)."""
    def __init__(self, name: str, hand: HandSpec) -> None: ...
    @staticmethod
    def names() -> list[str]:
        """The named synergies."""
    @staticmethod
    def linear(hand: HandSpec, s: ArrayLike, offset: ArrayLike) -> Synergy:
        """A linear synergy `targets = offset + S z` with S of shape (3N, k) in m."""
    @property
    def name(self) -> str:
        """The synergy's name (`linear` for `Synergy.linear`)."""
    @property
    def latent_dim(self) -> int:
        """Latent dimensions, k."""
    @property
    def dims(self) -> list[tuple[str, float, float, str]]:
        """Each latent dimension as `(name, low, high, unit)`: -1 maps to low, +1 to high."""
    def targets(self, z: ArrayLike) -> NDArray[np.float64]:
        """Latent (..., k) in [-1, 1] -> platform targets (..., N, 3), hand frame, m."""
    def actuators(self, z: ArrayLike) -> NDArray[np.float64]:
        """Latent (..., k) -> actuators (..., m) through hand IK and the projection."""

# The paper's characterisation experiments on one finger (deltahands.characterize).
def force_profile(
    base_radius: float, ee_radius: float, link_length: float, stroke: float, grid: int = ...
) -> dict[str, Any]: ...
def buckling(
    base_radius: float, ee_radius: float, link_length: float, stroke: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def lateral_vs_distance(
    base_radius: float, ee_radius: float, link_length: float, stroke: float, distances: list[float]
) -> NDArray[np.float64]: ...
def kinematic_error(
    base_radius: float,
    ee_radius: float,
    link_length: float,
    stroke: float,
    grid: int = ...,
    load: tuple[float, float, float] = ...,
) -> NDArray[np.float64]: ...
def finger_workspace_size(
    base_radius: float, ee_radius: float, link_length: float, stroke: float, grid: int = ...
) -> NDArray[np.float64]: ...

# The task registry and the batched envs (deltahands.tasks, deltahands.envs).
def tasks() -> list[dict[str, str]]: ...
def default_config(task: str) -> dict[str, Any]: ...
def resolve_config(
    task: str,
    hand: HandSpec | None = ...,
    arguments: dict[str, Any] | None = ...,
    task_config: dict[str, Any] | None = ...,
) -> dict[str, Any]: ...
def time_limit(
    task: str,
    hand: HandSpec | None = ...,
    arguments: dict[str, Any] | None = ...,
    task_config: dict[str, Any] | None = ...,
) -> int: ...
def make_batch(
    task: str,
    hand: HandSpec,
    num_envs: int,
    num_threads: int,
    arguments: dict[str, Any] | None = ...,
    task_config: dict[str, Any] | None = ...,
) -> Batch: ...
def physics_ceiling(
    hand: HandSpec, num_worlds: int, num_threads: int, control_steps: int = ..., task: str = ...
) -> float: ...
def substep_cost(task: str, hand: HandSpec, num_worlds: int = ..., control_steps: int = ...) -> float: ...
def substep_bodies(task: str, hand: HandSpec) -> list[str]: ...

class Batch:
    @property
    def task(self) -> str: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def observation_layout(self) -> list[tuple[str, int, bool]]: ...
    @property
    def info_keys(self) -> list[str]: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def config(self) -> dict[str, Any]: ...
    @property
    def autoreset_mode(self) -> str: ...
    @autoreset_mode.setter
    def autoreset_mode(self, mode: str) -> None: ...
    @property
    def pending_resets(self) -> NDArray[np.bool_]: ...
    @pending_resets.setter
    def pending_resets(self, pending: list[bool]) -> None: ...
    def set_time_limit(self, limit: int) -> None: ...
    def elapsed_steps(self, i: int) -> int: ...
    def get_state(self, i: int) -> bytes: ...
    def set_state(self, i: int, state: bytes) -> NDArray[np.float32]: ...
    def reset(self, seed: int | None = ..., mask: list[bool] | None = ...) -> NDArray[np.float32]: ...
    def step(
        self, actions: NDArray[np.float32]
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float32],
        NDArray[np.bool_],
        NDArray[np.bool_],
        NDArray[np.float32],
        dict[str, NDArray[Any]],
        dict[str, NDArray[Any]],
        NDArray[np.bool_],
    ]: ...
    def step_one(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, bool | float], NDArray[np.float32] | None]: ...
    def task_state(self, i: int) -> dict[str, Any]: ...
    def render_state(self, i: int) -> dict[str, Any]: ...
    def marker_observation(self) -> NDArray[np.float32]: ...
    def inject_fault(self, i: int) -> None: ...
    def inject_panic(self, i: int) -> None: ...

def grasp_defaults() -> dict[str, Any]: ...
def grasp_quality(
    points: ArrayLike,
    normals: ArrayLike,
    centers: ArrayLike,
    rho: ArrayLike,
    mu: float | None = ...,
    cone_edges: int | None = ...,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]: ...
def grasp_objects() -> list[str]: ...
def grasp_object(name: str) -> dict[str, Any]: ...
def grasp_samples(
    hand: HandSpec,
    object: str,
    seed: int,
    start: int,
    count: int,
    space: str = ...,
    mu: float | None = ...,
    cone_edges: int | None = ...,
    actuator_range: float | None = ...,
    squeeze: float | None = ...,
    contact_tolerance: float | None = ...,
) -> dict[str, NDArray[Any]]: ...
