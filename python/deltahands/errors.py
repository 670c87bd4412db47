"""The DeltaHands exception tree.

``DeltaHandsError`` is the root; the native layer raises these classes from one
place (``crates/deltahands-py/src/errors.rs``), so Python and Rust errors look the same.
"""

import gymnasium.error as _gym_error


class DeltaHandsError(Exception):
    """Root of every error raised by deltahands."""


class ConfigError(DeltaHandsError, ValueError):
    """A hand spec, scene or task config is invalid; the message names each field."""


class UnknownNameError(ConfigError):
    """An unknown preset, synergy or task name; the message lists the allowed names."""


class ArgumentError(DeltaHandsError, ValueError):
    """A call argument has the wrong shape, dtype, a non-finite value or is out of range."""


class UnknownArgumentError(ArgumentError, TypeError):
    """An unknown keyword argument; also a `TypeError`, as Python raises for one, so that
    clients that probe optional arguments (torchrl's `GymEnv`) drop it and go on."""


class MissingExtraError(DeltaHandsError, ImportError):
    """A feature needs an optional extra that is not installed; the message says which."""


class InternalError(DeltaHandsError, RuntimeError):
    """A bug in deltahands: a Rust panic during a call (a step, a reset, a constructor).
    The message names the operation and, for a step or reset, the env index; an env whose
    call panicked refuses every later call (its worlds may be half-stepped). Unlike pyo3's
    own `PanicException`, a `BaseException`, ``except Exception`` catches it."""


class UsefulStateUnavailable(DeltaHandsError):
    """An env does not expose what a task's useful-state test reads (the benchmark's
    training-free measure; for example the cube's needs the privileged observations)."""


class ClosedEnvironmentError(DeltaHandsError, _gym_error.ClosedEnvironmentError):
    """A call on an env after its `close()` (also Gymnasium's ClosedEnvironmentError)."""


__all__ = [
    "DeltaHandsError",
    "ConfigError",
    "UnknownNameError",
    "ArgumentError",
    "UnknownArgumentError",
    "ClosedEnvironmentError",
    "InternalError",
    "MissingExtraError",
    "UsefulStateUnavailable",
]
