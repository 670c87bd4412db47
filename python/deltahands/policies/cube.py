"""The cube's scripted policy: moves the pinch grasp itself: it keeps the four contact points on a
squeezed ring around the cube and shifts and turns that ring toward the goal with an
integral controller on the cube's position and yaw error (privileged observations), through
hand IK and the projection `P` into actuator commands (`control="actuators"`)."""

from __future__ import annotations

import numpy as np

from ..envs._common import layout_slices
from ..envs.cube import CubeRepositionEnv

SQUEEZE = 0.004  # m, as the env's reset grasp


class CubeScriptedPolicy:
    """Scripted policy for ``DeltaHands/CubeReposition-v0`` with ``control="actuators"``
    and ``privileged=True`` (it reads the cube pose and the goal error)."""

    def __init__(self, env, gain_position: float = 0.35, gain_yaw: float = 0.35, commands: str | None = None):
        # It always commands absolute actuator targets (`commands` is for the teachers of
        # `deltahands.training.demos`, which adapt them to the env's action space).
        u = env.unwrapped
        self.hand = u.hand
        self.layout = layout_slices(u.observation_layout)
        if "cube_pose" not in self.layout:
            raise ValueError("CubeScriptedPolicy needs privileged=True observations")
        g = self.hand.geometry(0)
        tip = self.hand.tip
        self.r = tip["radius"]
        self.offset = np.asarray(tip["offset"])
        self.z = (
            np.sqrt(g["link_length"] ** 2 - (g["base_radius"] - g["ee_radius"]) ** 2)
            + 0.5 * g["stroke"]
            + self.offset[2]
        )
        self.angles = np.asarray(self.hand.finger_angles)
        _, self.rot = self.hand.finger_frames()
        self.stroke = self.hand.actuator_stroke
        self.kp, self.ky = gain_position, gain_yaw
        self.env = u
        self.reset()

    def reset(self):
        self.shift = np.zeros(3)
        self.turn = 0.0
        self.half = self.env.task_state()["cube_half"] if isinstance(self.env, CubeRepositionEnv) else 0.015

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        err = obs[self.layout["goal_error"]]
        self.shift += self.kp * err[:3]
        self.turn += self.ky * err[3]
        rho = self.half + self.r - SQUEEZE
        # The ring in the hand frame (palm down: hand y = -world y, hand z = -world z).
        a = self.angles - self.turn
        tips = np.stack([rho * np.cos(a), rho * np.sin(a), np.full_like(a, self.z)], axis=1)
        tips += np.array([self.shift[0], -self.shift[1], -self.shift[2]])
        platforms = tips - np.einsum("kij,j->ki", self.rot, self.offset)
        act, _ = self.hand.ik(platforms)
        return (2.0 * act / self.stroke - 1.0).astype(np.float32)


def evaluate_cube_scripted(hand: str, episodes: int = 100, seed: int = 1000) -> float:
    """Success rate of the scripted policy over `episodes` seeded episodes."""
    import gymnasium as gym

    env = gym.make("DeltaHands/CubeReposition-v0", hand=hand)
    pol = CubeScriptedPolicy(env)
    wins = 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        pol.reset()
        while True:
            obs, _, term, trunc, info = env.step(pol(obs))
            if term or trunc:  # success is whether the goal is held at the last step
                wins += bool(info["is_success"])
                break
    return wins / episodes


def hold(env):
    """Actions that keep the cube in its reset grasp."""
    m = env.unwrapped.hand.num_actuators
    stroke = env.unwrapped.hand.actuator_stroke
    return lambda o: (2 * o[:, :m] / stroke - 1).astype(np.float32)


SCRIPTED = CubeScriptedPolicy
