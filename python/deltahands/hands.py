"""Resolve the ``hand=`` argument used across the package."""

from __future__ import annotations

import os

from ._native import HandSpec
from .errors import ArgumentError

#: The hand a command uses when none is named: the paper's 9-actuator hand (every task's
#: default too: its env's `hand` default comes from the Rust task registry).
DEFAULT_HAND = "paper-9"


def resolve_hand(hand) -> HandSpec:
    """A ``HandSpec`` from a spec, a preset name, TOML text, or the path of a TOML file."""
    if isinstance(hand, HandSpec):
        return hand
    if isinstance(hand, os.PathLike) or (
        isinstance(hand, str) and (hand.endswith(".toml") or "\n" in hand or "=" in hand)
    ):
        return HandSpec.from_toml(hand)
    if isinstance(hand, str):
        return HandSpec.preset(hand)
    raise ArgumentError(
        f"argument `hand`: expected a preset name ({', '.join(HandSpec.presets())}), "
        f"TOML text, a TOML path or a HandSpec, got {type(hand).__name__}"
    )
