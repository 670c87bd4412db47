"""Closed-form kinematics of one linear Delta finger, vectorised over leading dimensions.

Finger frame: origin at the centre of the base circle in the plane of the carriages at
zero actuation; z along the finger axis away from the palm (the fingertip has z > 0);
leg 0's axis at -90 deg (-y), leg 1 at +30 deg, leg 2 at +150 deg. Lengths in metres.
"""

from __future__ import annotations

import numpy as np

from . import _native
from ._arrays import as_f64

PAPER_GEOMETRY = dict(base_radius=0.020, ee_radius=0.006, link_length=0.045, stroke=0.020)


def delta_fk(a, base_radius, ee_radius, link_length, stroke=0.020) -> np.ndarray:
    """Platform centre (..., 3) for actuations ``a`` (..., 3), each in ``[0, stroke]`` m."""
    return _native.delta_fk(as_f64(a, "a"), float(base_radius), float(ee_radius), float(link_length), float(stroke))


def delta_ik(p, base_radius, ee_radius, link_length, stroke=0.020):
    """Actuations (..., 3) for platform positions ``p`` (..., 3), and ``reachable`` (...):
    every leg closes and every actuation lies in ``[0, stroke]``. Unreachable entries
    hold the unclamped closed-form values."""
    return _native.delta_ik(as_f64(p, "p"), float(base_radius), float(ee_radius), float(link_length), float(stroke))


def delta_jacobian(a, base_radius, ee_radius, link_length, stroke=0.020) -> np.ndarray:
    """``dp/da`` (..., 3, 3) of the FK at actuations ``a`` (..., 3)."""
    return _native.delta_jacobian(
        as_f64(a, "a"), float(base_radius), float(ee_radius), float(link_length), float(stroke)
    )


__all__ = ["delta_fk", "delta_ik", "delta_jacobian", "PAPER_GEOMETRY"]
