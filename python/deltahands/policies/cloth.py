"""The cloth's scripted fold: folds a cloth in half: two fingertip pairs pinch the corners of the
moving edge, the wrist carries them round the fold line and places them, the pairs open."""

from __future__ import annotations

import numpy as np

from ..envs._common import layout_slices
from ..hands import DEFAULT_HAND
from ._common import _run_episodes, deformable_summary, press_down


class ClothScriptedPolicy:
    """Scripted fold for ``DeltaHands/ClothFold-v0`` (one fold) with ``control="actuators"``
    and privileged observations (it reads the cloth keypoints and the fingertip positions),
    proving the task solvable with the paper's 9-actuator hand.

    The two fingertip pairs (the fingers on each side of the palm) each pinch the cloth near
    one corner of the edge that moves: the inner tip presses the cloth `inset_in` inside the
    edge (holding the patch under it), the outer tip, hovering just above the table outside
    the edge, slides in against it and the pair squeezes (a fold of the edge between them).
    Then the wrist carries the pinches round the fold line on a half circle as long as the
    cloth between patch and fold line (less `margin`, shrinking over the way, so the cloth is
    slack rather than dragged), places them `place` above the table beyond the line, and the
    outer tips open. Fingertip targets go through hand IK and the projection P; the wrist is
    a proportional velocity command.
    """

    PHASES = ("approach", "descend", "gather", "squeeze", "lift", "carry", "release", "retreat", "done")

    def __init__(
        self,
        env,
        inset_x=0.009,
        inset_in=0.010,
        gap=0.010,
        press=0.0003,
        hover=0.0004,
        squeeze=0.006,
        lift=0.008,
        hz=0.056,
        gather_steps=10,
        place=0.006,
        dtheta=0.15,
        margin=0.018,
        open=0.004,
        out=0.0,
        second: dict | None = None,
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
        # Each finger's direction from the palm centre in the world: palm down, hand y is world -y.
        self.w = np.stack([np.cos(a), -np.sin(a), np.zeros_like(a)], axis=1)
        self.folds = int(u.config.get("folds", 1))
        self.k1 = dict(
            inset_x=inset_x,
            inset_in=inset_in,
            gap=gap,
            press=press,
            hover=hover,
            squeeze=squeeze,
            lift=lift,
            hz=hz,
            gather_steps=gather_steps,
            place=place,
            dtheta=dtheta,
            margin=margin,
            open=open,
            out=out,
        )
        unknown = set(second or {}) - set(self.k1)
        if unknown:
            raise ValueError(f"second: unknown parameters {sorted(unknown)}; allowed: {sorted(self.k1)}")
        # The second fold carries a doubled strip half as long: its own radius margin etc.
        self.k2 = {**self.k1, **self.SECOND, **(second or {})}
        self.k = self.k1
        self.layout = layout_slices(u.observation_layout)
        if "fingertip_positions" not in self.layout:
            raise ValueError("ClothScriptedPolicy needs privileged=True observations")
        # `commands="actuators"`: actuator targets whatever the env's control (the teachers
        # of `deltahands.training.demos` adapt them to it).
        if u.config["wrist_yaw"] or (
            commands != "actuators" and u.action_space.shape[0] != self.hand.num_actuators + 3
        ):
            raise ValueError("ClothScriptedPolicy needs control='actuators' and wrist_yaw=False")
        self.reset()

    # The second fold's own parameters. Its outer tips end inside the doubled flap, so they
    # leave it sideways (`out`) and do not open. The doubled edge is short (45 mm) and
    # springy: its pinches sit nearer the ends and the edge (inset_x, inset_in), press
    # harder, and place lower (tuned on seeds 1000 to 1009, 5000 to 5029 and 6000 to 6059;
    # docs/cloth.md).
    SECOND: dict = {"out": 0.02, "open": 0.0, "inset_x": 0.005, "inset_in": 0.001, "press": 0.001, "place": 0.003}

    def reset(self):
        self.phase, self.t, self.c, self.theta, self.fold = 0, 0, None, 0.0, 0
        self.k = self.k1

    # Per fold, the keypoints (indices into the 9, see the env docstring) of the moving
    # edge's two ends, of the far point across that sets the direction it moves in, and of
    # the fold line. The first fold moves the edge (0,0)-(1,0) onto the (0,1) side; the
    # second folds the doubled strip that leaves across the other mid-line: its moving edge
    # runs from the crease end (0,0.5) to the corner (0,1) (under which the folded corner
    # (0,0) now lies) and goes onto the (1,*) side.
    FOLD_KEYPOINTS = ({"edge": (0, 1), "far": (0, 2), "line": (5, 6)}, {"edge": (5, 2), "far": (5, 6), "line": (8, 7)})

    def _keypoints(self, obs):
        kp = obs[self.layout["cloth_keypoints"]].reshape(9, 3).astype(float)
        kp[:, 2] = 0.0
        return kp

    def _plan(self, obs):
        k = self.k
        kp = self._keypoints(obs)
        f = self.FOLD_KEYPOINTS[self.fold]
        e0, e1 = kp[f["edge"][0]], kp[f["edge"][1]]
        ux = e1 - e0
        ux /= np.linalg.norm(ux)
        uy = kp[f["far"][1]] - kp[f["far"][0]]
        uy -= ux * (uy @ ux)
        self.uy = uy / np.linalg.norm(uy)
        # The pair of fingers on each end of the edge, and in each pair the one on the
        # cloth's side of it (inner) and the one outside (outer).
        self.corner = (self.w @ ux > 0).astype(int)
        self.inner = self.w @ self.uy > 0
        dy = self.uy * (k["inset_in"] - self.r)
        self.c = np.array([e0 + ux * k["inset_x"] + dy, e1 - ux * k["inset_x"] + dy])
        self.F = self.c.copy()
        self.R, self.phi0, self.phi1 = 0.0, 0.0, np.pi

    def _replan(self, obs):
        """At the start of the carry: the patch each inner fingertip holds (under it) rounds
        the fold line where it now is, at the cloth's length between them less a margin
        (slack, not drag)."""
        kp = self._keypoints(obs)
        tips = obs[self.layout["fingertip_positions"]].reshape(-1, 3).astype(float)
        f = self.FOLD_KEYPOINTS[self.fold]
        mid = 0.5 * (kp[f["line"][0]] + kp[f["line"][1]])
        inner = np.array([tips[(self.corner == c) & self.inner][0] for c in (0, 1)])
        patch = inner - np.array([0.0, 0.0, self.r])
        self.F = np.array([p - self.uy * ((p - mid) @ self.uy) for p in patch])
        self.F[:, 2] = 0.0
        d = np.array([np.linalg.norm((p - f)[:2]) for p, f in zip(patch, self.F, strict=False)]).mean()
        length = 0.5 * np.linalg.norm(kp[f["far"][1]] - kp[f["far"][0]]) - self.k["inset_in"]
        self.R = float(min(d, length))
        # Where the inner tip is relative to its patch, and the pinch point to the inner tip.
        self.phi1 = float(np.pi - np.arcsin(min(0.99, self.k["place"] / self.R)))

    def _arc(self, theta):
        """Pinch points and the inner tips' height (m) at progress theta (0 to pi)."""
        phi = self.phi1 * theta / np.pi
        # The radius shrinks by the margin over the way: slack, not drag.
        R = self.R - self.k["margin"] * (1 - np.cos(phi)) / 2
        patch = self.F - self.uy * (R * np.cos(phi))
        s_in = self.r - 0.5 * self.k["squeeze"]
        pts = patch - self.uy * s_in
        pts[:, 2] = 0.0
        return pts, self.r + R * np.sin(phi)

    def __call__(self, obs):
        k = self.k
        palm = np.asarray(self.env.task_state()["palm"])
        if self.PHASES[self.phase] == "done" and self.fold + 1 < self.folds:
            # The next fold starts from where this one left the cloth.
            self.fold += 1
            self.phase, self.t, self.c, self.theta = 0, 0, None, 0.0
            self.k = self.k2
        if self.c is None:
            self._plan(obs)
        name = self.PHASES[self.phase]
        self.t += 1
        r = self.r
        pts = self.c
        s_in, s_out = r, r + k["gap"]
        z_in, z_out = r - k["press"], r + k["hover"]
        up = 0.015
        if name == "carry" and self.t == 1:
            self._replan(obs)
        if name == "approach":
            pass
        elif name == "descend":
            up = 0.0
        elif name == "gather":
            up = 0.0
            f = min(1.0, self.t / k["gather_steps"])
            s_out = r + k["gap"] * (1 - f)
        elif name == "squeeze":
            up, s_in, s_out = 0.0, r - 0.5 * k["squeeze"], r - 0.5 * k["squeeze"]
        elif name == "lift":
            up, s_in, s_out = k["lift"], r - 0.5 * k["squeeze"], r - 0.5 * k["squeeze"]
            self.phase += 1  # no separate lift: the carry's arc starts on the table
            self.t = 0
            return self(obs)
        elif name == "carry":
            s_in = s_out = r - 0.5 * k["squeeze"]
            if np.abs(palm - self._palm_target(self.theta, z_in, z_out)).max() < 0.003:
                self.theta = min(np.pi, self.theta + k["dtheta"])
            pts, zc = self._arc(self.theta)
            up = zc - z_in
        elif name == "release":
            pts, zc = self._arc(np.pi)
            up, s_out = zc - z_in, r + k["open"]
        else:
            pts, zc = self._arc(np.pi)
            # Away from the fold line while rising by `out`: the outer tips, inside the
            # folded flap after the carry, leave it over its edge instead of lifting it.
            pts = pts + self.uy * k["out"]
            up, s_out = zc - z_in + 0.015, r + k["open"]
        palm_t = self._palm(pts, z_in, z_out, up)
        err = palm_t - palm
        wrist = np.clip(err / (0.1 * 0.05), -1, 1)
        # The hand keeps its shape about the pinch points; the wrist carries it there.
        shift = palm - palm_t
        tips_w = np.array(
            [pts[self.corner[j]] + self.uy * (s_in if self.inner[j] else -s_out) for j in range(len(self.inner))]
        )
        tips_w[:, 2] = np.where(self.inner, z_in, z_out) + up
        tips_w += shift
        h = np.stack([tips_w[:, 0] - palm[0], -(tips_w[:, 1] - palm[1]), palm[2] - tips_w[:, 2]], axis=1)
        act, ok = self.hand.ik(h - np.einsum("kij,j->ki", self.rot, self.offset))
        self.ok = ok
        out = np.concatenate([2 * act / self.stroke - 1, wrist]).astype(np.float32)
        m = self.hand.num_actuators
        settled = np.abs(obs[:m] - obs[m : 2 * m]).max() < 3e-4
        reached = np.abs(err).max() < 0.0015
        dur = {
            "approach": 60,
            "descend": 30,
            "gather": k["gather_steps"] + 6,
            "squeeze": 8,
            "lift": 30,
            "carry": 80,
            "release": 8,
            "retreat": 20,
            "done": 10**9,
        }[name]
        need_reach = name in ("approach", "descend", "lift", "retreat") or (name == "carry" and self.theta < np.pi)
        timed = name in ("gather", "squeeze", "release")
        if self.t > dur or (
            self.t >= 3 and (reached or not need_reach) and (settled or self.t > 12) and (not timed or self.t >= dur)
        ):
            self.phase = min(self.phase + 1, len(self.PHASES) - 1)
            self.t = 0
        return out

    def _palm(self, pts, z_in, z_out, up):
        xy = pts[:, :2].mean(axis=0)
        return np.array([xy[0], xy[1], self.k["hz"] + 0.5 * (z_in + z_out) + up])

    def _palm_target(self, theta, z_in, z_out):
        pts, zc = self._arc(theta)
        return self._palm(pts, z_in, z_out, zc - z_in)


def evaluate_cloth_scripted(hand: str = DEFAULT_HAND, episodes: int = 100, seed: int = 1000, **env_kwargs) -> dict:
    """Success rate, mean final normalised performance and mean and largest steps of the
    scripted fold over `episodes` seeded episodes."""
    wins, perf, steps = _run_episodes(
        "DeltaHands/ClothFold-v0", ClothScriptedPolicy, hand, episodes, seed, "normalized_performance", **env_kwargs
    )
    return deformable_summary(wins, episodes, perf, steps)


def hold(env):
    """The fingertips pressing on the cloth (the ceiling's scene)."""
    return press_down(env)


SCRIPTED = ClothScriptedPolicy
