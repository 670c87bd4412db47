"""DeltaHands gym: soft Delta-robot hands, simulated in Rust, for reinforcement learning.

>>> import deltahands as dh
>>> hand = dh.HandSpec.preset("paper-9")
>>> hand.num_actuators
9
"""

from . import grasp, kinematics, synergies
from ._native import HandSpec, __version__
from .errors import ArgumentError, ClosedEnvironmentError, ConfigError, DeltaHandsError, InternalError, UnknownNameError
from .synergies import Synergy

try:  # gymnasium is a dependency; registration is what a user expects on import
    from .tasks import entries as _register_envs

    _register_envs()
except ImportError:  # pragma: no cover
    pass

__all__ = [
    "HandSpec",
    "Synergy",
    "grasp",
    "kinematics",
    "synergies",
    "DeltaHandsError",
    "ConfigError",
    "UnknownNameError",
    "ArgumentError",
    "ClosedEnvironmentError",
    "InternalError",
    "__version__",
]
