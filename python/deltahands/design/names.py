"""Names the study and its report share: a design's name and a storage URL as printed."""

from __future__ import annotations

import re


def design_name(number: int) -> str:
    """The name of the design of trial `number` (its TOML is `designs/NAME.toml`)."""
    return f"design-{number:04d}"


def redact(url: str) -> str:
    """A storage URL without its password (what reports print)."""
    return re.sub(r"(://[^:/@]+):[^@]*@", r"\1:***@", url)
