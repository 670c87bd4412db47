"""Resolve the ``hand=`` argument used across the package."""

from __future__ import annotations

import os

from ._native import HandSpec
from .errors import ArgumentError

#: The hand a command uses when none is named: the paper's 9-actuator hand (every task's
#: default too: its env's `hand` default comes from the Rust task registry).
DEFAULT_HAND = "paper-9"


def hand_label(hand) -> str:
    """A short name for a hand, safe in folder names and dataset ids: a preset's name
    (`paper-9`), or for any other hand (a TOML path, TOML text, a `HandSpec`) its file's stem
    or spec name, sanitised, and 8 hex digits of the SHA-256 of its TOML, so two different
    hands never share a name (`myhand-3f2a9c1e`)."""
    import hashlib
    import re

    if isinstance(hand, str) and hand in HandSpec.presets():
        return hand
    spec = resolve_hand(hand)
    if spec.name in HandSpec.presets() and HandSpec.preset(spec.name).to_toml() == spec.to_toml():
        return spec.name
    stem = spec.name
    if isinstance(hand, (str, os.PathLike)) and str(hand).endswith(".toml") and "\n" not in str(hand):
        stem = os.path.splitext(os.path.basename(str(hand)))[0]
    stem = re.sub(r"[^a-z0-9_]+", "_", stem.lower()).strip("_")[:32] or "hand"
    return f"{stem}-{hashlib.sha256(spec.to_toml().encode()).hexdigest()[:8]}"


def resolve_hand(hand) -> HandSpec:
    """A ``HandSpec`` from a spec, a preset name, TOML text, or the path of a TOML file.

    A ``HandSpec`` is used as it is; an ``os.PathLike`` is a path; a str that contains a newline
    is TOML text; a str that ends in ``.toml`` or names an existing file is a path (a regular
    file of at most 64 kB); any other str is a preset name. A str is never read as TOML text
    because of an ``=`` (``HandSpec.from_toml_str`` takes one-line TOML text).
    """
    if isinstance(hand, HandSpec):
        return hand
    if isinstance(hand, os.PathLike):
        return HandSpec.from_toml(hand)
    if isinstance(hand, str) and "\n" in hand:
        return HandSpec.from_toml_str(hand)
    if isinstance(hand, str) and (hand.endswith(".toml") or os.path.lexists(hand)):
        return HandSpec.from_toml(hand)
    if isinstance(hand, str):
        return HandSpec.preset(hand)
    raise ArgumentError(
        f"argument `hand`: expected a preset name ({', '.join(HandSpec.presets())}), "
        f"TOML text, a TOML path or a HandSpec, got {type(hand).__name__}"
    )
