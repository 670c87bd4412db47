"""The cable's scripted straightening: straightens a cable: a fingertip pair pinches it near an end, lifts
it and carries it to its place on a straight line, then the other end, and again."""

from __future__ import annotations

import numpy as np

from ..envs._common import layout_slices
from ..hands import DEFAULT_HAND
from ._common import _run_episodes, deformable_summary, press_down


class CableScriptedPolicy:
    """Scripted straightening for ``DeltaHands/CableArrange-v0`` (``goal="straight"``) with
    ``control="actuators"``, ``wrist_yaw=False`` and privileged observations (it reads the
    cable's particles), the paper's "grasping and sliding": the hand lays the cable along
    its principal axis through its centroid (moved so both ends fit in the wrist's reach).
    For each end in turn, the end farther from its place first: one fingertip pair pinches
    the cable `grab` particles from the end (the pair squeezing across it, along world y
    when the cable runs more along x, else along x; the other pair beyond the end over
    bare table), lifts it `lift` off the table, carries it in a straight line to its place
    at `speed` per step (stopping early once the cable is taut), puts it down and opens.
    Up to `drags` carries, until the normalised performance reaches `stop`. Fingertip
    targets go through hand IK and the projection P; the wrist is a proportional velocity
    command. Its success rates are in docs/cable.md."""

    PHASES = ("approach", "descend", "close", "carry", "lower", "open", "rise", "done")

    def __init__(
        self,
        env,
        grab=1,
        gap=0.006,
        squeeze=0.006,
        sep=0.036,
        low=0.0005,
        lift=0.012,
        high=0.02,
        hz=0.060,
        speed=0.004,
        reach=0.96,
        taut=0.96,
        box=0.115,
        drags=7,
        stop=0.85,
        close_steps=12,
        replan=False,
        commands: str | None = None,
    ):
        u = env.unwrapped
        self.env = u
        self.hand = u.hand
        tip = self.hand.tip
        self.r = tip["radius"]
        self.offset = np.asarray(tip["offset"])
        _, self.rot = self.hand.finger_frames()
        self.stroke = np.asarray(self.hand.actuator_stroke)
        a = np.asarray(self.hand.finger_angles)
        self.w = np.stack([np.cos(a), -np.sin(a), np.zeros_like(a)], axis=1)
        self.layout = layout_slices(u.observation_layout)
        if "cable_particles" not in self.layout:
            raise ValueError("CableScriptedPolicy needs privileged=True observations")
        # `commands="actuators"`: actuator targets whatever the env's control (the teachers
        # of `deltahands.training.demos` adapt them to it).
        if u.config["wrist_yaw"] or (
            commands != "actuators" and u.action_space.shape[0] != self.hand.num_actuators + 3
        ):
            raise ValueError("CableScriptedPolicy needs control='actuators' and wrist_yaw=False")
        if u.config.get("goal", "straight") != "straight":
            raise ValueError("CableScriptedPolicy straightens the cable: it needs goal='straight'")
        self.k = dict(
            grab=grab,
            gap=gap,
            squeeze=squeeze,
            sep=sep,
            low=low,
            lift=lift,
            high=high,
            hz=hz,
            speed=speed,
            reach=reach,
            taut=taut,
            box=box,
            drags=drags,
            stop=stop,
            close_steps=close_steps,
            replan=replan,
        )
        self.reset()

    def reset(self):
        self.phase, self.t, self.drag, self.plan, self.goals = 0, 0, 0, None, None

    def _cable(self, obs):
        return obs[self.layout["cable_particles"]].reshape(-1, 3).astype(float)

    def _goals(self, x, L):
        """The line the cable is laid along: its principal axis through its centroid,
        moved so that both ends fit in the wrist's reach."""
        n = len(x)
        c = x[:, :2].mean(0)
        q = x[:, :2] - c
        _, V = np.linalg.eigh(q.T @ q)
        v = V[:, 1]
        if (x[-1, :2] - x[0, :2]) @ v < 0:
            v = -v
        half = 0.5 * self.k["reach"] * L
        lim = np.maximum(self.k["box"] - half * np.abs(v), 0.0)
        c = np.clip(c, -lim, lim)
        return {0: np.r_[c - half * v, 0.0], n - 1: np.r_[c + half * v, 0.0]}

    def _plan(self, obs):
        x = self._cable(obs)
        n = len(x)
        L = self.env.task_state()["length"]
        if self.goals is None or (self.k["replan"] and self.drag % 2 == 0):
            self.goals = self._goals(x, L)
            d0 = np.linalg.norm(x[0, :2] - self.goals[0][:2])
            d1 = np.linalg.norm(x[-1, :2] - self.goals[n - 1][:2])
            self.order = [0, n - 1] if d0 >= d1 else [n - 1, 0]
        e = self.order[self.drag % 2]
        g = self.k["grab"]
        gi, inner = (e + g, e + g + 3) if e == 0 else (e - g, e - g - 3)
        G = x[gi].copy()
        G[2] = 0.0
        t_out = x[e] - x[inner]
        t_out[2] = 0.0
        t_out /= np.linalg.norm(t_out) + 1e-12
        # Squeeze across the cable: along world y if it runs more along x, else along x.
        a = np.array([0.0, 1.0, 0.0]) if abs(t_out[0]) >= abs(t_out[1]) else np.array([1.0, 0.0, 0.0])
        b = np.array([a[1], a[0], 0.0])
        # The pinching pair on the cable's side of the grab point, the other pair beyond
        # the end (over bare table).
        side_out = np.sign(t_out @ b) or 1.0
        pinch = np.sign(self.w @ b) != side_out
        self.plan = dict(
            G=G, T=self.goals[e], a=a, b=b, side_out=side_out, pinch=pinch, sa=np.sign(self.w @ a), L=L, gi=gi
        )
        self.s = 0.0

    def _point(self):
        p = self.plan
        d = p["T"] - p["G"]
        dist = np.linalg.norm(d)
        return p["G"] + d * min(1.0, self.s / max(dist, 1e-9)), dist

    def _tips(self, pt, closed):
        p, k, r = self.plan, self.k, self.r
        half = (r - 0.5 * k["squeeze"]) if closed else (r + k["gap"])
        tips = np.empty((len(self.w), 3))
        for j in range(len(self.w)):
            base = pt if p["pinch"][j] else pt + p["b"] * (p["side_out"] * k["sep"])
            tips[j] = base + p["a"] * (p["sa"][j] * half)
        return tips

    def __call__(self, obs):
        k = self.k
        if self.plan is None:
            self._plan(obs)
        p = self.plan
        name = self.PHASES[self.phase]
        self.t += 1
        palm = np.asarray(self.env.task_state()["palm"])
        z_table = self.r + k["low"]
        closed = name in ("close", "carry", "lower")
        pt = p["G"]
        if name == "approach":
            z = z_table + k["high"]
        elif name in ("descend", "close"):
            z = z_table
        elif name == "carry":
            pt, _ = self._point()
            z = z_table + k["lift"] * min(1.0, self.t / 3)
        elif name in ("lower", "open"):
            pt, _ = self._point()
            z = z_table
        else:
            pt, _ = self._point()
            z = z_table + k["high"]
        tips_w = self._tips(pt, closed)
        tips_w[:, 2] = z
        palm_t = np.r_[tips_w[:, :2].mean(0), z + k["hz"]]
        err = palm_t - palm
        wrist = np.clip(err / (0.1 * 0.05), -1, 1)
        tips_w += palm - palm_t
        h = np.stack([tips_w[:, 0] - palm[0], -(tips_w[:, 1] - palm[1]), palm[2] - tips_w[:, 2]], axis=1)
        act, ok = self.hand.ik(h - np.einsum("kij,j->ki", self.rot, self.offset))
        out = np.concatenate([2 * act / self.stroke - 1, wrist]).astype(np.float32)
        reached = np.abs(err).max() < 0.002
        st = None
        if name == "approach" and (reached or self.t > 40):
            self.phase, self.t = 1, 0
        elif name == "descend" and ((reached and self.t > 2) or self.t > 15):
            self.phase, self.t = 2, 0
        elif name == "close":
            st = self.env.task_state()
            if (st["pinched"] and self.t > 3) or self.t > k["close_steps"]:
                self.phase, self.t = 3, 0
        elif name == "carry":
            if np.abs(err[:2]).max() < 0.004:
                self.s += k["speed"]
            _, dist = self._point()
            x = self._cable(obs)
            taut = np.linalg.norm(x[-1] - x[0]) >= k["taut"] * p["L"]
            if (self.s >= dist and np.abs(err[:2]).max() < 0.002) or taut or self.t > 80:
                self.phase, self.t = 4, 0
        elif name == "lower" and (reached or self.t > 6):
            self.phase, self.t = 5, 0
        elif name == "open" and self.t > 4:
            self.phase, self.t = 6, 0
        elif name == "rise" and (reached or self.t > 10):
            self.phase, self.t = 7, 0
        elif name == "done":
            self.drag += 1
            if self.drag < k["drags"] and self.env.task_state()["normalized_performance"] < k["stop"]:
                self.phase, self.t, self.plan = 0, 0, None
        return out


def evaluate_cable_scripted(hand: str = DEFAULT_HAND, episodes: int = 100, seed: int = 1000, **env_kwargs) -> dict:
    """Success rate, mean final normalised performance and mean and largest steps of the
    scripted straightening over `episodes` seeded episodes."""
    wins, perf, steps = _run_episodes(
        "DeltaHands/CableArrange-v0", CableScriptedPolicy, hand, episodes, seed, "normalized_performance", **env_kwargs
    )
    return deformable_summary(wins, episodes, perf, steps)


def hold(env):
    """The fingertips pressing on the cable (the ceiling's scene)."""
    return press_down(env)


SCRIPTED = CableScriptedPolicy
