"""Teleoperation commands to env actions.

The page's sliders (and a tracker through `deltahands.teleop`) say what the hand should do
in one of three spaces: actuator targets (m), platform targets per finger (hand frame, m)
or a software synergy's latent. `ActionMapper` turns such a command into an action of the
env's own action space: its control (actuators, fingertips or a synergy, converting
between them through IK, FK and a latent fit) and its mode (absolute, or delta, where the
action moves the driver's target toward the command by at most `DELTA_SCALE` per step, as
`deltahands.training.demos` does for the scripted teachers). The wrist's dimensions, when the env
has them, follow the keyboard.
"""

from __future__ import annotations

import numpy as np

from .. import teleop
from ..errors import ArgumentError

#: The delta mode's step of a normalised target per unit action (crates/deltahands-sim
#: control.rs DELTA_SCALE).
DELTA_SCALE = 0.1
#: Keys that drive the wrist's action dimensions, in their order: x, y, z, yaw.
WRIST_KEYS = (("d", "a"), ("w", "s"), ("r", "f"), ("q", "e"))


def wrist_action(keys: str, dim: int) -> np.ndarray:
    """The wrist's part of an action (`dim` values, x, y, z velocity then the yaw rate, in
    [-1, 1]) from the keys held: D/A x, W/S y, R/F z (up/down), Q/E yaw."""
    keys = (keys or "").lower()
    out = np.zeros(dim, np.float32)
    for i, (plus, minus) in enumerate(WRIST_KEYS[:dim]):
        out[i] = float(plus in keys) - float(minus in keys)
    return out


class ActionMapper:
    """Commands in actuators, fingertips or a synergy latent to actions of `env`."""

    def __init__(self, env):
        u = env.unwrapped
        self.hand = u.hand
        self.m = u.hand.num_actuators
        self.n = u.hand.num_fingers
        self.stroke = np.asarray(u.hand.actuator_stroke, float)
        self.control = u._kwargs["control"]
        self.delta = u._kwargs["action_mode"] == "delta"
        self.synergy = None
        if self.control == "actuators":
            hand_dim = self.m
        elif self.control == "fingertips":
            ws = u.hand.workspace(resolution=11)  # the driver's boxes (control.rs ActionMap::new)
            self.lo, self.hi = np.asarray(ws["finger_min"]), np.asarray(ws["finger_max"])
            hand_dim = 3 * self.n
        elif self.control.startswith("synergy:"):
            self.synergy = self.control.split(":", 1)[1]
            hand_dim = teleop._synergy(self.synergy, self.hand).latent_dim
        else:
            raise ArgumentError(
                f"argument `control`: the viewer drives actuators, fingertips or synergy:<name>, not {self.control!r}"
            )
        self.hand_dim = hand_dim
        self.wrist_dim = int(env.action_space.shape[0]) - hand_dim
        self.layout = {}
        i = 0
        for name, size, _ in u.observation_layout:
            self.layout[name] = slice(i, i + size)
            i += size
        self.target = np.zeros(hand_dim)

    def from_actuators(self, a) -> np.ndarray:
        """The normalised target in the env's control space that stands for actuators `a` (m)."""
        a = np.clip(np.asarray(a, float), 0.0, self.stroke)
        if self.control == "actuators":
            return 2.0 * a / self.stroke - 1.0
        if self.control == "fingertips":
            return self.from_tips(self.hand.fk(a))
        return teleop.fit_latent(a, self.synergy, self.hand, z0=self.target)

    def from_tips(self, tips) -> np.ndarray:
        t = np.asarray(tips, float).reshape(self.n, 3)
        if self.control != "fingertips":
            return self.from_actuators(self.hand.ik(t)[0])
        return np.clip(2.0 * (t - self.lo) / (self.hi - self.lo) - 1.0, -1, 1).reshape(-1)

    def from_latent(self, name: str, z) -> np.ndarray:
        z = np.clip(np.asarray(z, float), -1, 1)
        if self.control == f"synergy:{name}":
            return z
        return self.from_actuators(teleop._synergy(name, self.hand).actuators(z))

    def actuators(self, target) -> np.ndarray:
        """Actuator targets (m) of a normalised target in the env's control space."""
        t = np.asarray(target, float)
        if self.control == "actuators":
            return 0.5 * (t + 1.0) * self.stroke
        if self.control == "fingertips":
            tips = self.lo + 0.5 * (t.reshape(self.n, 3) + 1.0) * (self.hi - self.lo)
            return np.asarray(self.hand.ik(tips)[0], float)
        return np.asarray(teleop._synergy(self.synergy, self.hand).actuators(t), float)

    def reset(self, obs) -> None:
        """Track the driver's target from a reset's observation (its actuator targets)."""
        a = (
            np.asarray(obs[self.layout["actuator_targets"]], float)
            if "actuator_targets" in self.layout
            else 0.5 * self.stroke
        )
        self.target = self.from_actuators(a)

    def action(self, target, wrist=None) -> np.ndarray:
        """The env action that moves the driver toward normalised `target` (and the wrist
        by `wrist`, zeros if None)."""
        target = np.clip(np.asarray(target, float), -1, 1)
        if self.delta:
            out = np.clip((target - self.target) / DELTA_SCALE, -1, 1)
            self.target = np.clip(self.target + DELTA_SCALE * out, -1, 1)
        else:
            out = target
            self.target = target
        w = np.zeros(self.wrist_dim, np.float32) if wrist is None else np.asarray(wrist, np.float32)[: self.wrist_dim]
        return np.concatenate([out.astype(np.float32), w]).astype(np.float32)

    def observe(self, obs, action) -> None:
        """Follow an action that did not come from `action` (a policy's), in delta mode."""
        a = np.asarray(action, float)[: self.hand_dim]
        if self.delta:
            self.target = np.clip(self.target + DELTA_SCALE * np.clip(a, -1, 1), -1, 1)
        else:
            self.target = np.clip(a, -1, 1)
