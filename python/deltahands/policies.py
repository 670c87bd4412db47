"""Scripted reference policies: baselines, and proof that the goals are reachable.

``CapScriptedPolicy`` turns a screw cap by a gait: close the fingers on the cap, twist the
grasp ring, open, turn the ring back, and again; each phase ends when the actuators have
reached their targets (non-privileged observations only).

``ClothScriptedPolicy`` folds a cloth in half: two fingertip pairs pinch the corners of the
moving edge, the wrist carries them round the fold line and places them, the pairs open.

``CableScriptedPolicy`` straightens a cable: a fingertip pair pinches it near an end, lifts
it and carries it to its place on a straight line, then the other end, and again.

``CubeScriptedPolicy`` moves the pinch grasp itself: it keeps the four contact points on a
squeezed ring around the cube and shifts and turns that ring toward the goal with an
integral controller on the cube's position and yaw error (privileged observations), through
hand IK and the projection `P` into actuator commands (`control="actuators"`).
"""

from __future__ import annotations

import numpy as np

from .envs.cube import CubeRepositionEnv

SQUEEZE = 0.004  # m, as the env's reset grasp


def _slices(layout):
    out, i = {}, 0
    for name, size, _ in layout:
        out[name] = slice(i, i + size)
        i += size
    return out


class CubeScriptedPolicy:
    """Scripted policy for ``DeltaHands/CubeReposition-v0`` with ``control="actuators"``
    and ``privileged=True`` (it reads the cube pose and the goal error)."""

    def __init__(self, env, gain_position: float = 0.35, gain_yaw: float = 0.35, commands: str | None = None):
        # It always commands absolute actuator targets (`commands` is for the teachers of
        # `deltahands.demos`, which adapt them to the env's action space).
        u = env.unwrapped
        self.hand = u.hand
        self.layout = _slices(u.observation_layout)
        if "cube_pose" not in self.layout:
            raise ValueError("CubeScriptedPolicy needs privileged=True observations")
        g = self.hand.geometry(0)
        tip = self.hand.tip
        self.r = tip["radius"]
        self.offset = np.asarray(tip["offset"])
        self.z = np.sqrt(g["link_length"] ** 2 - (g["base_radius"] - g["ee_radius"]) ** 2) + 0.5 * g["stroke"] + self.offset[2]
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


class _Ring:
    """Actuator commands that put the contact tips on a ring about the palm axis."""

    def __init__(self, hand):
        g = hand.geometry(0)
        tip = hand.tip
        self.hand = hand
        self.r = tip["radius"]
        self.offset = np.asarray(tip["offset"])
        self.z = np.sqrt(g["link_length"] ** 2 - (g["base_radius"] - g["ee_radius"]) ** 2) + 0.5 * g["stroke"] + self.offset[2]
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

    def __init__(self, env, twist: float = 0.8, squeeze: float = 0.006, gap: float = 0.003, tolerance: float = 2e-4, timeout: int = 40, cap_radius: float = 0.015, commands: str | None = None):
        u = env.unwrapped
        self.ring = _Ring(u.hand)
        self.m = u.hand.num_actuators
        self.twist, self.tol, self.timeout = twist, tolerance, timeout
        self.closed = cap_radius + self.ring.r - squeeze
        self.open = cap_radius + self.ring.r + gap
        # `commands="actuators"` commands actuator targets whatever the env's control (the
        # teachers of `deltahands.demos` adapt them).
        control = commands or u._kwargs["control"]
        self.synergy = None
        if control == "synergy:circle":
            from .synergies import Synergy

            self.synergy = Synergy("circle", u.hand)
            # The platform circle under the tip ring (the tips sit at an offset from the
            # platforms), and the platforms' height.
            ring = self.ring
            plat = lambda rho: np.stack([rho * np.cos(ring.angles), rho * np.sin(ring.angles), np.full(len(ring.angles), ring.z)], 1) - np.einsum("kij,j->ki", ring.rot, ring.offset)
            self._plat_r = lambda rho: float(np.linalg.norm(plat(rho)[:, :2], axis=1).mean())
            self._plat_z = float(plat(self.closed)[:, 2].mean())
        elif control != "actuators":
            raise ValueError(f"CapScriptedPolicy drives control='actuators' or 'synergy:circle', not {control!r}")
        self.wrist = bool(u._kwargs["wrist"])
        layout = _slices(u.observation_layout)
        self.remove = bool(u._kwargs["remove"]) and self.wrist and "cap_angle" in layout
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
            return np.array([np.clip(2 * (v - lo) / (hi - lo) - 1, -1, 1) for v, (_, lo, hi, _) in zip(value, self.synergy.dims)], np.float32)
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

    def __init__(self, env, inset_x=0.009, inset_in=0.010, gap=0.010, press=0.0003, hover=0.0004, squeeze=0.006, lift=0.008, hz=0.056, gather_steps=10, place=0.006, dtheta=0.15, margin=0.018, open=0.004, out=0.0, second: dict | None = None, commands: str | None = None):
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
        self.folds = int(u._kwargs.get("folds", 1))
        self.k1 = dict(inset_x=inset_x, inset_in=inset_in, gap=gap, press=press, hover=hover, squeeze=squeeze, lift=lift, hz=hz, gather_steps=gather_steps, place=place, dtheta=dtheta, margin=margin, open=open, out=out)
        unknown = set(second or {}) - set(self.k1)
        if unknown:
            raise ValueError(f"second: unknown parameters {sorted(unknown)}; allowed: {sorted(self.k1)}")
        # The second fold carries a doubled strip half as long: its own radius margin etc.
        self.k2 = {**self.k1, **self.SECOND, **(second or {})}
        self.k = self.k1
        self.layout = _slices(u.observation_layout)
        if "fingertip_positions" not in self.layout:
            raise ValueError("ClothScriptedPolicy needs privileged=True observations")
        # `commands="actuators"`: actuator targets whatever the env's control (the teachers
        # of `deltahands.demos` adapt them to it).
        if u._kwargs["wrist_yaw"] or (commands != "actuators" and u.action_space.shape[0] != self.hand.num_actuators + 3):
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
        d = np.array([np.linalg.norm((p - f)[:2]) for p, f in zip(patch, self.F)]).mean()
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
        tips_w = np.array([pts[self.corner[j]] + self.uy * (s_in if self.inner[j] else -s_out) for j in range(len(self.inner))])
        tips_w[:, 2] = np.where(self.inner, z_in, z_out) + up
        tips_w += shift
        h = np.stack([tips_w[:, 0] - palm[0], -(tips_w[:, 1] - palm[1]), palm[2] - tips_w[:, 2]], axis=1)
        act, ok = self.hand.ik(h - np.einsum("kij,j->ki", self.rot, self.offset))
        self.ok = ok
        out = np.concatenate([2 * act / self.stroke - 1, wrist]).astype(np.float32)
        m = self.hand.num_actuators
        settled = np.abs(obs[:m] - obs[m:2 * m]).max() < 3e-4
        reached = np.abs(err).max() < 0.0015
        dur = {"approach": 60, "descend": 30, "gather": k["gather_steps"] + 6, "squeeze": 8, "lift": 30, "carry": 80, "release": 8, "retreat": 20, "done": 10**9}[name]
        need_reach = name in ("approach", "descend", "lift", "retreat") or (name == "carry" and self.theta < np.pi)
        timed = name in ("gather", "squeeze", "release")
        if self.t > dur or (self.t >= 3 and (reached or not need_reach) and (settled or self.t > 12) and (not timed or self.t >= dur)):
            self.phase = min(self.phase + 1, len(self.PHASES) - 1)
            self.t = 0
        return out

    def _palm(self, pts, z_in, z_out, up):
        xy = pts[:, :2].mean(axis=0)
        return np.array([xy[0], xy[1], self.k["hz"] + 0.5 * (z_in + z_out) + up])

    def _palm_target(self, theta, z_in, z_out):
        pts, zc = self._arc(theta)
        return self._palm(pts, z_in, z_out, zc - z_in)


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

    def __init__(self, env, grab=1, gap=0.006, squeeze=0.006, sep=0.036, low=0.0005, lift=0.012, high=0.02, hz=0.060, speed=0.004, reach=0.96, taut=0.96, box=0.115, drags=7, stop=0.85, close_steps=12, replan=False, commands: str | None = None):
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
        self.layout = _slices(u.observation_layout)
        if "cable_particles" not in self.layout:
            raise ValueError("CableScriptedPolicy needs privileged=True observations")
        # `commands="actuators"`: actuator targets whatever the env's control (the teachers
        # of `deltahands.demos` adapt them to it).
        if u._kwargs["wrist_yaw"] or (commands != "actuators" and u.action_space.shape[0] != self.hand.num_actuators + 3):
            raise ValueError("CableScriptedPolicy needs control='actuators' and wrist_yaw=False")
        if u._kwargs.get("goal", "straight") != "straight":
            raise ValueError("CableScriptedPolicy straightens the cable: it needs goal='straight'")
        self.k = dict(grab=grab, gap=gap, squeeze=squeeze, sep=sep, low=low, lift=lift, high=high, hz=hz, speed=speed, reach=reach, taut=taut, box=box, drags=drags, stop=stop, close_steps=close_steps, replan=replan)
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
        self.plan = dict(G=G, T=self.goals[e], a=a, b=b, side_out=side_out, pinch=pinch, sa=np.sign(self.w @ a), L=L, gi=gi)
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


def _run_episodes(env_id: str, policy_cls, hand: str, episodes: int, seed: int, metric: str, **env_kwargs):
    """Run a scripted policy on seeded episodes: (successes, final `info[metric]` of each
    episode, steps of each successful one)."""
    import gymnasium as gym

    env = gym.make(env_id, hand=hand, **env_kwargs)
    pol = policy_cls(env)
    wins, finals, steps = 0, [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        pol.reset()
        n = 0
        while True:
            obs, _, term, trunc, info = env.step(pol(obs))
            n += 1
            if term or trunc:
                wins += bool(info["is_success"])
                finals.append(info[metric])
                if info["is_success"]:
                    steps.append(n)
                break
    return wins, finals, steps


def evaluate_cap_scripted(hand: str = "paper-9", episodes: int = 100, seed: int = 1000, **env_kwargs) -> dict:
    """Success rate, mean turns and mean steps of the scripted gait over `episodes`
    seeded episodes."""
    wins, turns, steps = _run_episodes("DeltaHands/CapTwist-v0", CapScriptedPolicy, hand, episodes, seed, "turns", **env_kwargs)
    return {"success": wins / episodes, "turns": float(np.mean(turns)), "steps": float(np.mean(steps)) if steps else float("nan")}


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


def evaluate_cloth_scripted(hand: str = "paper-9", episodes: int = 100, seed: int = 1000, **env_kwargs) -> dict:
    """Success rate, mean final normalised performance and mean and largest steps of the
    scripted fold over `episodes` seeded episodes."""
    wins, perf, steps = _run_episodes("DeltaHands/ClothFold-v0", ClothScriptedPolicy, hand, episodes, seed, "normalized_performance", **env_kwargs)
    return {
        "success": wins / episodes,
        "normalized_performance": float(np.mean(perf)),
        "steps": float(np.mean(steps)) if steps else float("nan"),
        "max_steps": int(max(steps)) if steps else 0,
    }


def evaluate_cable_scripted(hand: str = "paper-9", episodes: int = 100, seed: int = 1000, **env_kwargs) -> dict:
    """Success rate, mean final normalised performance and mean and largest steps of the
    scripted straightening over `episodes` seeded episodes."""
    wins, perf, steps = _run_episodes("DeltaHands/CableArrange-v0", CableScriptedPolicy, hand, episodes, seed, "normalized_performance", **env_kwargs)
    return {
        "success": wins / episodes,
        "normalized_performance": float(np.mean(perf)),
        "steps": float(np.mean(steps)) if steps else float("nan"),
        "max_steps": int(max(steps)) if steps else 0,
    }


__all__ = [
    "CubeScriptedPolicy",
    "evaluate_cube_scripted",
    "CapScriptedPolicy",
    "evaluate_cap_scripted",
    "ClothScriptedPolicy",
    "evaluate_cloth_scripted",
    "CableScriptedPolicy",
    "evaluate_cable_scripted",
]
