"""The cap's scripted gait: turns a screw cap by a gait: close the fingers on the cap, twist the
grasp ring, open, turn the ring back, and again; each phase ends when the actuators have
reached their targets (non-privileged observations only)."""

from __future__ import annotations

import numpy as np

from ..envs._common import layout_slices
from ..hands import DEFAULT_HAND
from ._common import _run_episodes


class _Ring:
    """Actuator commands that put the contact tips on a ring about the palm axis."""

    def __init__(self, hand):
        g = hand.geometry(0)
        tip = hand.tip
        self.hand = hand
        self.r = tip["radius"]
        self.offset = np.asarray(tip["offset"])
        self.z = (
            np.sqrt(g["link_length"] ** 2 - (g["base_radius"] - g["ee_radius"]) ** 2)
            + 0.5 * g["stroke"]
            + self.offset[2]
        )
        self.angles = np.asarray(hand.finger_angles)
        _, self.rot = hand.finger_frames()
        self.stroke = np.asarray(hand.actuator_stroke)

    def actuators(self, rho: float, turn: float, shift=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Normalised actuator targets for tips on a ring of radius `rho` (m) turned by
        `turn` (rad, counter-clockwise seen from above: the palm-down hand frame turns the
        other way), shifted by `shift` (world x, y, z, m)."""
        a = self.angles - turn
        tips = np.stack([rho * np.cos(a), rho * np.sin(a), np.full_like(a, self.z)], axis=1)
        tips += np.array([shift[0], -shift[1], -shift[2]])
        platforms = tips - np.einsum("kij,j->ki", self.rot, self.offset)
        act, _ = self.hand.ik(platforms)
        return (2.0 * act / self.stroke - 1.0).astype(np.float32)


class CapScriptedPolicy:
    """Scripted gait for ``DeltaHands/CapTwist-v0`` with ``action_mode="absolute"`` and
    ``control="actuators"`` or ``"synergy:circle"`` (the paper's opening synergy: the gait
    is then a path in its radius and twist): grasp, twist by `twist` rad, release, return,
    regrasp.

    It reads only the actuator positions and targets; a phase ends when every actuator is
    within `tolerance` (m) of its target, or after `timeout` steps. With ``remove=True``,
    ``wrist=True`` and privileged observations it also takes the cap off: once the cap's
    turns reach the thread's release it closes on the cap and lifts the wrist."""

    PHASES = ("close", "twist", "open", "return")

    def __init__(
        self,
        env,
        twist: float = 0.8,
        squeeze: float = 0.006,
        gap: float = 0.003,
        tolerance: float = 2e-4,
        timeout: int = 40,
        cap_radius: float = 0.015,
        commands: str | None = None,
    ):
        u = env.unwrapped
        self.ring = _Ring(u.hand)
        self.m = u.hand.num_actuators
        self.twist, self.tol, self.timeout = twist, tolerance, timeout
        self.closed = cap_radius + self.ring.r - squeeze
        self.open = cap_radius + self.ring.r + gap
        # `commands="actuators"` commands actuator targets whatever the env's control (the
        # teachers of `deltahands.training.demos` adapt them).
        control = commands or u.config["control"]
        self.synergy = None
        if control == "synergy:circle":
            from ..synergies import Synergy

            self.synergy = Synergy("circle", u.hand)
            # The platform circle under the tip ring (the tips sit at an offset from the
            # platforms), and the platforms' height.
            ring = self.ring
            plat = lambda rho: (
                np.stack([rho * np.cos(ring.angles), rho * np.sin(ring.angles), np.full(len(ring.angles), ring.z)], 1)
                - np.einsum("kij,j->ki", ring.rot, ring.offset)
            )
            self._plat_r = lambda rho: float(np.linalg.norm(plat(rho)[:, :2], axis=1).mean())
            self._plat_z = float(plat(self.closed)[:, 2].mean())
        elif control != "actuators":
            raise ValueError(f"CapScriptedPolicy drives control='actuators' or 'synergy:circle', not {control!r}")
        self.wrist = bool(u.config["wrist"])
        layout = layout_slices(u.observation_layout)
        self.remove = bool(u.config["remove"]) and self.wrist and "cap_angle" in layout
        self._turns = layout["cap_angle"].start + 2 if "cap_angle" in layout else None
        self._level = layout["target_turns"].start
        self.reset()

    def reset(self):
        self.phase, self.t, self.lifting = 0, 0, False

    def _command(self, phase: int) -> np.ndarray:
        name = self.PHASES[phase]
        rho = self.closed if name in ("close", "twist") else self.open
        turn = 0.5 * self.twist if name in ("twist", "open") else -0.5 * self.twist
        if self.synergy is not None:
            # Latent in [-1, 1] per dimension: radius, twist (hand frame: the palm-down
            # hand turns the other way), height.
            value = [self._plat_r(rho), -turn, self._plat_z]
            return np.array(
                [
                    np.clip(2 * (v - lo) / (hi - lo) - 1, -1, 1)
                    for v, (_, lo, hi, _) in zip(value, self.synergy.dims, strict=False)
                ],
                np.float32,
            )
        return self.ring.actuators(rho, turn)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        pos, tgt = obs[: self.m], obs[self.m : 2 * self.m]
        self.t += 1
        reached = self.t > 1 and (np.abs(pos - tgt).max() < self.tol or self.t > self.timeout)
        up = 0.0
        if self.remove and not self.lifting and obs[self._turns] >= obs[self._level]:
            # The thread has let go: grasp the cap where it is, then lift.
            self.lifting, self.phase, self.t = True, 1, 0
        elif self.lifting:
            up = 1.0 if reached or self.t > self.timeout else 0.0
        elif reached:
            self.phase, self.t = (self.phase + 1) % 4, 0
        out = self._command(self.phase if not self.lifting else 1)
        if self.lifting:
            # Closed on the cap at the end of the twist, wherever the gait was.
            out = self.ring.actuators(self.closed, 0.5 * self.twist) if self.synergy is None else self._command(1)
        if self.wrist:
            out = np.concatenate([out, np.array([0.0, 0.0, up, 0.0], np.float32)])
        return out.astype(np.float32)


def evaluate_cap_scripted(hand: str = DEFAULT_HAND, episodes: int = 100, seed: int = 1000, **env_kwargs) -> dict:
    """Success rate, mean turns and mean steps of the scripted gait over `episodes`
    seeded episodes."""
    wins, turns, steps = _run_episodes(
        "DeltaHands/CapTwist-v0", CapScriptedPolicy, hand, episodes, seed, "turns", **env_kwargs
    )
    return {
        "success": wins / episodes,
        "turns": float(np.mean(turns)),
        "steps": float(np.mean(steps)) if steps else float("nan"),
    }


def hold(env):
    """The scripted gait's closed grasp on the cap."""
    close = CapScriptedPolicy(env)._command(0)
    return lambda o: np.tile(close, (o.shape[0], 1))


SCRIPTED = CapScriptedPolicy
