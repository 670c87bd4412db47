"""Argument handling shared by every DeltaHands env: one place for the checks, so every
task raises the same clear errors."""

from __future__ import annotations

import os

import numpy as np

from ..errors import ArgumentError, UnknownArgumentError
from ..hands import resolve_hand

CONTROLS = ("actuators", "fingertips", "synergy:<name>")
ACTION_MODES = ("absolute", "delta")


def default_threads(num_envs: int) -> int:
    return 1 if num_envs == 1 else max(1, os.cpu_count() or 1)


#: The most worlds one vector env holds (a cloth world is about 0.3 MB, a cube's less): a
#: bound, so that a typo does not exhaust the machine's memory.
MAX_ENVS = 4096


def max_threads() -> int:
    """The most rayon threads an env may ask for: four per core, at least 64 (more threads
    than worlds or cores only cost memory and start-up)."""
    return max(64, 4 * (os.cpu_count() or 1))


def check_num_envs(num_envs) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= MAX_ENVS:
        raise ArgumentError(f"argument `num_envs`: expected an integer in [1, {MAX_ENVS}], got {num_envs!r}")
    return int(num_envs)


def check_num_threads(num_threads, num_envs: int) -> int:
    if num_threads is None:
        return default_threads(num_envs)
    hi = max_threads()
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)) or not 1 <= num_threads <= hi:
        raise ArgumentError(
            f"argument `num_threads`: expected an integer in [1, {hi}] or None (all cores), got {num_threads!r}"
        )
    return int(num_threads)


def check_seed(seed):
    """A reset seed: None or an integer in [0, 2**64) (the worlds' generators are 64-bit)."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise ArgumentError(f"argument `seed`: expected None or an integer in [0, 2**64), got {seed!r}")
    return int(seed)


def check_render_mode(render_mode, allowed=(None, "rgb_array")):
    if render_mode not in allowed:
        raise ArgumentError(f"argument `render_mode`: allowed {allowed}, got {render_mode!r}")
    return render_mode


def reject_unknown(kwargs: dict, allowed):
    if kwargs:
        # Python's own wording for a TypeError of this kind, which probing clients match
        # (torchrl's GymEnv drops an optional `frameskip` on "unexpected keyword argument 'frameskip'").
        names = sorted(kwargs)
        what = f"an unexpected keyword argument {names[0]!r}" if len(names) == 1 else "unexpected keyword arguments "
        what += "" if len(names) == 1 else ", ".join(repr(n) for n in names)
        raise UnknownArgumentError(f"got {what}; allowed: {', '.join(sorted(allowed))}")


def as_actions(actions, shape) -> np.ndarray:
    """Validate and convert a batch of actions to contiguous float32 in [-1, 1].

    Any real dtype is accepted and converted; wrong shapes, non-numeric dtypes and NaN or
    inf raise `ArgumentError`. Finite values outside [-1, 1] are clipped to the box (the
    action space's bounds; documented in each env's docstring)."""
    try:
        arr = np.asarray(actions)
    except Exception as exc:
        raise ArgumentError(f"argument `actions`: not an array of numbers ({exc})") from None
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ArgumentError(f"argument `actions`: expected real numbers, got dtype {arr.dtype}")
    if arr.shape != tuple(shape):
        raise ArgumentError(f"argument `actions`: expected shape {tuple(shape)}, got {arr.shape}")
    # Finiteness is checked and the clip done in the input's precision (at least float64),
    # so that a finite 1e300 is clipped, not overflowed to inf by the cast to float32.
    wide = arr if np.issubdtype(arr.dtype, np.floating) and arr.dtype.itemsize >= 8 else arr.astype(np.float64)
    if not np.isfinite(wide).all():
        raise ArgumentError("argument `actions`: values must be finite (no NaN or inf)")
    return np.ascontiguousarray(np.clip(wide, -1.0, 1.0).astype(np.float32))


__all__ = [
    "resolve_hand",
    "check_num_envs",
    "check_num_threads",
    "check_render_mode",
    "reject_unknown",
    "as_actions",
    "default_threads",
]


def layout_slices(layout) -> dict[str, slice]:
    """The slice of each term of an observation layout (`env.observation_layout`:
    (name, size, unit) in order)."""
    out, i = {}, 0
    for name, size, _ in layout:
        out[name] = slice(i, i + size)
        i += size
    return out


#: The Version History entries every task shares (appended to each env's docstring).
VERSION_HISTORY_SHARED = """    - v0, 2026-12-24 (same id; every rollout bit-identical): the time limit has one owner,
      the env itself (Rust counts and truncates). The id is registered without
      `max_episode_steps`, so `gymnasium.make` adds no `TimeLimit` wrapper; a level's own
      limit applies without being passed (the warning about the registered limit is gone),
      and `env.spec.max_episode_steps` reports the env's limit. `gymnasium.make(id,
      max_episode_steps=N)` is now Gymnasium's `TimeLimit` above the env's own limit (it can
      only shorten episodes); `task_config={"max_episode_steps": N}` sets the env's own.
    - v0, 2026-12-24, later (same id, dynamics unchanged): the vector env's default
      `autoreset_mode` is next-step, as Gymnasium 1.x's own vector envs (it was same-step),
      so Gymnasium's vector wrappers and CleanRL-style loops work on the default
      `gym.make_vec`; same-step and disabled stay selectable. No version bump: the single
      env, the SB3 `VecEnv` (always same-step), every reward, termination and trained
      result are unchanged, and code written for same-step that reads `final_obs` fails
      loudly (the key is absent) rather than silently. An unknown keyword argument raises
      `UnknownArgumentError`, also a `TypeError` worded as Python's own.
"""
