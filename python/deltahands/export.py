"""Hand models for other simulators: write a hand as MJCF or URDF, close the URDF's loops
in PyBullet, and render an MJCF model with MuJoCo's offscreen renderer.

The models themselves are built in Rust (``HandSpec.to_mjcf``, ``HandSpec.to_urdf``,
``HandSpec.urdf_loops``); ``docs/export.md`` documents their names, masses and limits.
MuJoCo and PyBullet are optional: they are imported only by the functions that need them.
"""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from .errors import ArgumentError
from .hands import resolve_hand

FORMATS = ("mjcf", "urdf")
BASES = ("fixed", "free")


def sidecar_path(urdf_path) -> pathlib.Path:
    """Where the loop-closure sidecar of a URDF file goes: ``hand.urdf`` -> ``hand.loops.json``."""
    p = pathlib.Path(urdf_path)
    return p.with_name(p.stem + ".loops.json")


def export(hand, format: str, out, base: str = "fixed") -> list[pathlib.Path]:
    """Write ``hand`` (a HandSpec, preset name or TOML path) as ``format`` to ``out``.

    ``mjcf`` writes one file; ``urdf`` writes the URDF and its sidecar beside it
    (:func:`sidecar_path`). Returns the paths written.
    """
    if format not in FORMATS:
        raise ArgumentError(f"argument `format`: allowed: {', '.join(FORMATS)}; got {format!r}")
    if base not in BASES:
        raise ArgumentError(f"argument `base`: allowed: {', '.join(BASES)}; got {base!r}")
    spec = resolve_hand(hand)
    out = pathlib.Path(out)
    if format == "mjcf":
        files = {out: spec.to_mjcf(base)}
    else:
        files = {out: spec.to_urdf(base), sidecar_path(out): spec.urdf_loops(base)}
    for path, text in files.items():
        try:
            path.write_text(text)
        except OSError as exc:
            raise ArgumentError(f"argument `out`: cannot write {str(path)!r} ({exc.strerror or exc})") from None
    return list(files)


class PyBulletHand:
    """An exported URDF loaded into PyBullet with its loops closed.

    Loads ``urdf_path`` (base fixed or free as the sidecar says; a free base starts at the
    mount pose), adds one point-to-point constraint per loop in the sidecar, switches off
    PyBullet's default velocity motors on the passive joints, and drives every carriage
    with a position motor. PyBullet does not honour URDF ``<mimic>``, so
    :meth:`set_actuators` commands each carriage from the coupling: a shared actuator
    sends the same target to all the carriages it drives.
    """

    def __init__(self, urdf_path, loops_path=None, client: int = 0, max_force: float | None = None):
        try:
            import pybullet as p
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("PyBulletHand needs pybullet: pip install pybullet") from exc
        self._p = p
        self.client = client
        loops_path = sidecar_path(urdf_path) if loops_path is None else pathlib.Path(loops_path)
        self.sidecar = json.loads(pathlib.Path(loops_path).read_text())
        fixed = self.sidecar["base"] == "fixed"
        mount = self.sidecar["mount"]
        kwargs = {}
        if not fixed:
            kwargs = {"basePosition": mount["position"], "baseOrientation": p.getQuaternionFromEuler(mount["rpy"])}
        self.body = p.loadURDF(
            str(urdf_path), useFixedBase=fixed, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client, **kwargs
        )
        self.link = {p.getBodyInfo(self.body, physicsClientId=client)[0].decode(): -1}
        self.joint = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            self.joint[info[1].decode()] = j
            self.link[info[12].decode()] = j
        if not fixed:
            # A free base's frame in PyBullet is its centre of mass; place the palm frame
            # (URDF link frame) at the mount pose instead.
            com, orn = self._com_frame(-1)
            pos, quat = p.multiplyTransforms(mount["position"], kwargs["baseOrientation"], com, orn)
            p.resetBasePositionAndOrientation(self.body, pos, quat, physicsClientId=client)
        self.constraints = []
        for c in self.sidecar["loops"]:
            parent, child = self.link[c["parent_link"]], self.link[c["child_link"]]
            cid = p.createConstraint(
                self.body,
                parent,
                self.body,
                child,
                p.JOINT_POINT2POINT,
                [0, 0, 0],
                self._in_com_frame(parent, c["parent_point"]),
                self._in_com_frame(child, c["child_point"]),
                physicsClientId=client,
            )
            if max_force is not None:
                p.changeConstraint(cid, maxForce=max_force, physicsClientId=client)
            self.constraints.append(cid)
        self.carriages = [self.joint[j] for a in self.sidecar["actuators"] for j in a["joints"]]
        passive = [
            j
            for j in self.joint.values()
            if j not in self.carriages and p.getJointInfo(self.body, j, physicsClientId=client)[2] != p.JOINT_FIXED
        ]
        p.setJointMotorControlArray(
            self.body, passive, p.VELOCITY_CONTROL, forces=[0.0] * len(passive), physicsClientId=client
        )
        self.set_actuators(np.zeros(len(self.sidecar["actuators"])))

    def _com_frame(self, link: int):
        info = self._p.getDynamicsInfo(self.body, link, physicsClientId=self.client)
        return info[3], info[4]

    def _in_com_frame(self, link: int, point):
        # PyBullet's constraint frames are the links' inertial frames, not their URDF frames.
        com, orn = self._com_frame(link)
        inv_pos, inv_orn = self._p.invertTransform(com, orn)
        return self._p.multiplyTransforms(inv_pos, inv_orn, point, [0, 0, 0, 1])[0]

    def set_actuators(self, actuators) -> None:
        """Position targets, m, one per hand actuator (within its range in the sidecar)."""
        a = np.asarray(actuators, dtype=float).reshape(-1)
        acts = self.sidecar["actuators"]
        if a.shape != (len(acts),) or not np.all(np.isfinite(a)):
            raise ArgumentError(f"argument `actuators`: expected {len(acts)} finite values, got shape {a.shape}")
        for v, act in zip(a, acts, strict=False):
            lo, hi = act["range"]
            if not lo - 1e-12 <= v <= hi + 1e-12:
                raise ArgumentError(f"argument `actuators`: {act['name']} = {v} m is outside [{lo}, {hi}] m")
            for name in act["joints"]:
                self._p.setJointMotorControl2(
                    self.body,
                    self.joint[name],
                    self._p.POSITION_CONTROL,
                    targetPosition=float(v),
                    force=40.0,
                    physicsClientId=self.client,
                )

    def _frame(self, link: int):
        p = self._p
        if link == -1:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
            com, corn = self._com_frame(-1)
            inv = p.invertTransform(com, corn)
            return p.multiplyTransforms(pos, orn, *inv)
        s = p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)
        return s[4], s[5]

    def platform_positions(self) -> np.ndarray:
        """Platform centres (N, 3) in the palm frame, m: compare with ``HandSpec.fk``."""
        p = self._p
        palm = self._frame(self.link[self.sidecar["palm_link"]])
        inv = p.invertTransform(*palm)
        out = []
        for f in self.sidecar["fingers"]:
            pos, orn = self._frame(self.link[f["platform_link"]])
            out.append(p.multiplyTransforms(*inv, pos, orn)[0])
        return np.array(out)


def render_mjcf(
    xml: str,
    path,
    actuators=None,
    width: int = 960,
    height: int = 720,
    azimuth: float = 60.0,
    elevation: float = -15.0,
    distance: float | None = None,
) -> np.ndarray:
    """Render an exported MJCF model to a PNG with MuJoCo's offscreen renderer.

    Adds a floor, a light and a sky to a copy of the model (the export has neither), sets the
    actuators (default: mid-stroke), lets the mechanism settle for 1 s with gravity off,
    and renders. Headless machines need ``MUJOCO_GL=egl`` before mujoco is first imported
    (set here when unset and mujoco is not imported yet).
    Returns the image as an (height, width, 3) uint8 array.
    """
    import sys

    imported_before = "mujoco" in sys.modules
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from PIL import Image

    scene = (
        '<asset><texture name="render_sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.78 0.84 0.9" '
        'width="64" height="64"/></asset>\n'
        '<worldbody>\n<light name="render_key" pos="0.3 -0.3 0.6" dir="-0.5 0.5 -1" directional="true" '
        'diffuse="0.7 0.7 0.7"/>\n'
        '<geom name="render_floor" type="plane" size="0.5 0.5 0.01" rgba="0.92 0.92 0.9 1" contype="0" '
        'conaffinity="0"/>'
    )
    model = mujoco.MjModel.from_xml_string(xml.replace("<worldbody>", scene, 1))
    model.opt.gravity[:] = 0
    model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
    model.vis.global_.offheight = max(height, model.vis.global_.offheight)
    data = mujoco.MjData(model)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    data.ctrl[:] = 0.5 * (lo + hi) if actuators is None else np.asarray(actuators, dtype=float)
    mujoco.mj_step(model, data, nstep=int(round(1.0 / model.opt.timestep)))
    palm = model.body("palm").id
    cam = mujoco.MjvCamera()
    cam.lookat[:] = data.xpos[palm] + data.xmat[palm].reshape(3, 3) @ np.array([0.0, 0.0, 0.025])
    cam.distance = distance if distance is not None else 4.5 * float(model.geom("palm").size[0])
    cam.azimuth, cam.elevation = azimuth, elevation
    try:
        renderer = mujoco.Renderer(model, height, width)
    except mujoco.FatalError as exc:
        hint = (
            " (mujoco was imported before MUJOCO_GL was set: set MUJOCO_GL=egl before importing it)"
            if imported_before
            else ""
        )
        raise RuntimeError(f"MuJoCo's offscreen renderer could not start: {exc}{hint}") from exc
    with renderer:
        renderer.update_scene(data, camera=cam)
        img = renderer.render()
    Image.fromarray(img).save(path)
    return img
