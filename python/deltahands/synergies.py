"""Software synergies in fingertip space (paper section V-B).

A synergy maps a latent vector ``z`` in ``[-1, 1]^k`` to N platform targets in the hand
frame; hand IK and the projection ``P`` then give the actuators, ``A = P * IK(S(z))``.
Ranges are fitted to each hand's workspace when the synergy is built.

==============  ====  ==============================================================
name            k     latent dimensions (-1 -> low, +1 -> high)
==============  ====  ==============================================================
``square``      4     centre_x, centre_y (m), spread: tip distance from the centre (m),
                      height (m). Paper's folding / cable synergy.
``circle``      3     radius (m), twist about the palm axis (rad), height (m). Paper's
                      opening synergy.
``circle_xy``   5     as ``circle`` plus the circle centre's x and y (m).
``linear``      k     ``targets = offset + S z`` with any (3N, k) matrix ``S``
                      (:meth:`Synergy.linear`), the paper's general ``S X``.
==============  ====  ==============================================================
"""

from __future__ import annotations

from ._native import Synergy

#: Latent sizes of the named synergies on a hand with any number of fingers.
LATENT_SIZES = {"square": 4, "circle": 3, "circle_xy": 5}


def names() -> list[str]:
    """Names accepted by ``Synergy(name, hand)``."""
    return list(Synergy.names())


def latent_size(name: str) -> int:
    """Latent dimension of a named synergy."""
    from .errors import UnknownNameError

    try:
        return LATENT_SIZES[name]
    except KeyError:
        raise UnknownNameError(f"unknown synergy `{name}`; allowed: {', '.join(names())}") from None


__all__ = ["Synergy", "names", "latent_size", "LATENT_SIZES"]
