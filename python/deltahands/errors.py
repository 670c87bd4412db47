"""The DeltaHands exception tree.

``DeltaHandsError`` is the root; the native layer raises these classes from one
place (``crates/deltahands-py/src/errors.rs``), so Python and Rust errors look the same.
"""


class DeltaHandsError(Exception):
    """Root of every error raised by deltahands."""


class ConfigError(DeltaHandsError, ValueError):
    """A hand spec, scene or task config is invalid; the message names each field."""


class UnknownNameError(ConfigError):
    """An unknown preset, synergy or task name; the message lists the allowed names."""


class ArgumentError(DeltaHandsError, ValueError):
    """A call argument has the wrong shape, dtype, a non-finite value or is out of range."""


__all__ = ["DeltaHandsError", "ConfigError", "UnknownNameError", "ArgumentError"]
