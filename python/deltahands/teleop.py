"""Teleoperation: operator fingertip positions to actuators, the paper's ``A = P IK(S X)``.

A tracker (a Leap Motion, MediaPipe hands, a data glove, the viewer's sliders) reports the
operator's fingertips ``X``, k points in its own frame. :func:`retarget` maps them to the
hand's actuators in three steps:

1. :class:`OperatorFrame` takes the points into the *hand frame* (origin at the palm
   centre, z along the fingers, away from the palm; x and y as the hand's finger angles are
   measured, finger k sits at ``hand.finger_angles[k]`` about z). On the mounted hands of
   the tasks the palm faces down, so hand z is world -z and hand y is world -y.
2. The synergy ``S`` coordinates them: a named software synergy (``square``, the paper's
   ``S_folding``; ``circle``, its ``S_opening``; ``circle_xy``) reads its latent from the
   points' geometry (their centroid, mean distance from it, mean height and, for the
   twist, their turn about the centroid from a reference pose), so any number k >= 1 of
   operator fingers drives any hand; a linear synergy (``Synergy.linear``) takes the 3k
   coordinates as its latent, ``targets = offset + S X``; ``None`` uses the points as the
   N platform targets themselves.
3. Hand IK and the projection ``P`` (``hand.ik``) give the actuators, metres.

Positions are metres. Platform targets are the Delta platforms' centres (``hand.fk``); a
fingertip's contact tip sits ``hand.tip["offset"]`` from its platform.

Examples:
    >>> import numpy as np
    >>> import deltahands as dh
    >>> from deltahands import teleop
    >>> hand = dh.HandSpec.preset("paper-9")
    >>> X = dh.Synergy("circle", hand).targets(np.array([0.0, 0.5, 0.0]))   # 4 tips, hand frame
    >>> z = teleop.latent(X, "circle", hand)
    >>> bool(np.allclose(z, [0.0, 0.5, 0.0]))
    True
    >>> teleop.retarget(X, "circle", hand).shape
    (9,)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ArgumentError
from .hands import resolve_hand
from .synergies import Synergy
from .synergies import names as synergy_names

#: The geometric feature each latent dimension of the named synergies is read from.
_FEATURES = ("centre_x", "centre_y", "spread", "radius", "height", "twist")


@dataclass(frozen=True)
class OperatorFrame:
    """The tracker's frame in the hand frame: ``p_hand = scale * rotation @ (p - origin)``.

    ``origin`` is the tracker point that maps to the palm centre (metres, tracker frame),
    ``rotation`` the tracker axes in hand axes (3 x 3), ``scale`` the operator-to-hand
    size ratio (a human hand spans about twice a DeltaHand: 0.5 is a good start)."""

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0

    def to_hand(self, points) -> np.ndarray:
        """Tracker-frame points (k, 3) in the hand frame."""
        R = np.asarray(self.rotation, float)
        if R.shape != (3, 3):
            raise ArgumentError(f"argument `frame.rotation`: expected shape (3, 3), got {list(R.shape)}")
        o = np.asarray(self.origin, float).reshape(3)
        return float(self.scale) * (np.asarray(points, float) - o) @ R.T

    @staticmethod
    def palm_down() -> OperatorFrame:
        """A tracker in world axes (z up) above a palm-down hand: hand y = -y, hand z = -z."""
        return OperatorFrame(rotation=np.diag([1.0, -1.0, -1.0]))


def _points(X) -> np.ndarray:
    x = np.asarray(X, float)
    if x.ndim == 1 and x.size % 3 == 0 and x.size > 0:
        x = x.reshape(-1, 3)
    if x.ndim != 2 or x.shape[1] != 3 or len(x) == 0:
        raise ArgumentError(
            f"argument `X`: expected operator fingertips of shape (3k,) or (k, 3), got {list(np.shape(X))}"
        )
    if not np.isfinite(x).all():
        raise ArgumentError("argument `X`: operator fingertips must be finite")
    return x


_SYNERGIES: dict[tuple[str, str], Synergy] = {}


def _synergy(synergy, hand) -> Synergy:
    """A Synergy object for a name or an object (named synergies cached per hand: building
    one fits its ranges to the workspace)."""
    if isinstance(synergy, Synergy):
        return synergy
    if not isinstance(synergy, str):
        raise ArgumentError(
            f"argument `synergy`: expected None, a name ({', '.join(synergy_names())}) or a Synergy, got "
            f"{type(synergy).__name__}"
        )
    name = synergy.removeprefix("synergy:")
    key = (name, hand.to_toml())
    if key not in _SYNERGIES:
        _SYNERGIES[key] = Synergy(name, hand)  # raises UnknownNameError listing the names
    return _SYNERGIES[key]


def _features(p: np.ndarray, reference: np.ndarray | None, angles: np.ndarray) -> dict[str, float]:
    c = p.mean(axis=0)
    d = p[:, :2] - c[:2]
    ang = np.arctan2(d[:, 1], d[:, 0])
    if reference is not None:
        rd = reference[:, :2] - reference.mean(axis=0)[:2]
        rest = np.arctan2(rd[:, 1], rd[:, 0])
    elif len(p) == len(angles):
        rest = angles
    else:  # no twist to read (the synergies with one refuse this case before)
        rest = ang
    # Wrapped differences, so a turn through +-pi of one finger does not flip the mean.
    turn = np.angle(np.mean(np.exp(1j * (ang - rest))))
    spread = float(np.linalg.norm(d, axis=1).mean())
    return {"centre_x": c[0], "centre_y": c[1], "spread": spread, "radius": spread, "height": c[2], "twist": turn}


def latent(X, synergy, hand, *, frame: OperatorFrame | None = None, reference=None) -> np.ndarray:
    """The latent in [-1, 1]^k of `synergy` that the operator fingertips `X` (3k or (k, 3),
    tracker frame) stand for.

    Named synergies read each latent dimension from the points' geometry in the hand frame
    and scale it onto the synergy's range (``Synergy.dims``), clipped. The twist is the
    points' mean turn about their centroid from `reference` (the operator's neutral pose,
    same shape and frame as `X`); without one, from the hand's finger angles, which needs k
    equal to the hand's finger count. A linear synergy takes the hand-frame coordinates
    themselves (3k of them must be its latent size)."""
    spec = resolve_hand(hand)
    s = _synergy(synergy, spec)
    p = (frame or OperatorFrame()).to_hand(_points(X))
    if s.name == "linear":
        if p.size != s.latent_dim:
            raise ArgumentError(f"argument `X`: the linear synergy takes {s.latent_dim} coordinates, got {p.size}")
        return p.reshape(-1)
    dims = s.dims
    ref = None
    if reference is not None:
        ref = (frame or OperatorFrame()).to_hand(_points(reference))
        if ref.shape != p.shape:
            raise ArgumentError(
                f"argument `reference`: expected the shape of X, {list(p.shape)}, got {list(ref.shape)}"
            )
    elif any(d[0] == "twist" for d in dims) and len(p) != spec.num_fingers:
        raise ArgumentError(
            f"argument `reference`: {s.name}'s twist needs the operator's neutral pose when X has {len(p)} points "
            f"and the hand {spec.num_fingers} fingers"
        )
    f = _features(p, ref, np.asarray(spec.finger_angles))
    z = np.empty(len(dims))
    for i, (name, lo, hi, _unit) in enumerate(dims):
        if name not in f:
            raise ArgumentError(
                f"argument `synergy`: {s.name}'s dimension {name!r} has no tracker feature (known: "
                f"{', '.join(_FEATURES)})"
            )
        z[i] = 2.0 * (f[name] - lo) / (hi - lo) - 1.0
    return np.clip(z, -1.0, 1.0)


def retarget(X, synergy, hand, *, frame: OperatorFrame | None = None, reference=None) -> np.ndarray:
    """Actuator targets (m, one per actuator) for operator fingertips `X`: ``A = P IK(S X)``.

    `synergy` is a name (``square``, ``circle``, ``circle_xy``, with or without the
    ``synergy:`` prefix), a ``Synergy`` (a linear one takes X as its latent) or None (X
    holds one platform target per finger, hand frame after `frame`). Targets outside a
    finger's workspace come out as the IK's nearest reachable actuation (clamped to the
    strokes)."""
    spec = resolve_hand(hand)
    if synergy is None:
        p = (frame or OperatorFrame()).to_hand(_points(X))
        if len(p) != spec.num_fingers:
            raise ArgumentError(
                f"argument `X`: without a synergy X holds one target per finger, {spec.num_fingers} for {spec.name}, "
                f"got {len(p)}"
            )
        return np.asarray(spec.ik(p)[0], float)
    return np.asarray(
        _synergy(synergy, spec).actuators(latent(X, synergy, spec, frame=frame, reference=reference)), float
    )


def fit_latent(actuators, synergy, hand, z0=None) -> np.ndarray:
    """The latent in [-1, 1]^k whose actuators come closest to `actuators` (m), in strokes
    (damped Gauss-Newton, as the env's driver fits a synergy's target): how the viewer
    turns actuator or fingertip sliders into a synergy action."""
    spec = resolve_hand(hand)
    s = _synergy(synergy, spec)
    stroke = np.asarray(spec.actuator_stroke)
    a = np.asarray(actuators, float)
    k = s.latent_dim
    z = np.zeros(k) if z0 is None else np.clip(np.asarray(z0, float), -1, 1)

    def res(z):
        return (np.asarray(s.actuators(z)) - a) / stroke

    r = res(z)
    for _ in range(20):
        # One-sided differences pointing into the box: the latent may sit on a bound.
        eps = np.where(z > 0, -1e-4, 1e-4)
        jac = ((np.asarray(s.actuators(z[None, :] + np.diag(eps))) - a) / stroke - r).T / eps
        step = np.linalg.solve(jac.T @ jac + 1e-6 * np.eye(k), -jac.T @ r)
        # Halve a step that does not help: the clipped strokes make the map kinked.
        for _ in range(8):
            zn = np.clip(z + step, -1, 1)
            rn = res(zn)
            if rn @ rn < r @ r:
                break
            step = 0.5 * step
        else:
            break
        moved = np.abs(zn - z).max()
        z, r = zn, rn
        if moved < 1e-7:
            break
    return z


__all__ = ["OperatorFrame", "latent", "retarget", "fit_latent"]
