"""The export API and command: files written, names, and named errors for bad input.
(MuJoCo's check of the kinematics is in test_export_mujoco.py; the URDF tree's FK with the
loops closed is checked in crates/deltahands-core/tests/export.rs.)"""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import deltahands as dh
from deltahands.export import export, sidecar_path


def run(*args):
    return subprocess.run([sys.executable, "-m", "deltahands.cli", *args], capture_output=True, text=True, timeout=120)


def test_cli_writes_mjcf_and_urdf_with_its_sidecar(tmp_path):
    r = run("export", "--hand", "paper-5", "--format", "mjcf", "--out", str(tmp_path / "h.xml"))
    assert r.returncode == 0, r.stderr
    root = ET.parse(tmp_path / "h.xml").getroot()
    assert root.tag == "mujoco" and root.get("model") == "paper-5"
    assert [a.get("name") for a in root.iter("position")] == [f"actuator{j}" for j in range(5)]
    r = run("export", "--hand", "paper-5", "--format", "urdf", "--out", str(tmp_path / "h.urdf"), "--base", "free")
    assert r.returncode == 0, r.stderr
    assert "h.loops.json" in r.stdout
    robot = ET.parse(tmp_path / "h.urdf").getroot()
    assert robot.tag == "robot" and robot.find("link").get("name") == "palm"
    loops = json.loads((tmp_path / "h.loops.json").read_text())
    assert loops["base"] == "free" and len(loops["loops"]) == 5 * 4
    assert loops["actuators"][0]["joints"] == [f"finger{k}_slide0" for k in range(4)]


def test_a_toml_hand_exports(tmp_path):
    toml = tmp_path / "mine.toml"
    toml.write_text(dh.HandSpec.preset("two-finger").to_toml().replace('name = "two-finger"', 'name = "mine"'))
    paths = export(str(toml), "urdf", tmp_path / "mine.urdf")
    assert paths == [tmp_path / "mine.urdf", tmp_path / "mine.loops.json"]
    assert sidecar_path("a/b.urdf").as_posix() == "a/b.loops.json"


def test_bad_format_is_a_named_error(tmp_path):
    with pytest.raises(dh.ArgumentError, match="`format`.*mjcf, urdf.*'sdf'"):
        export("paper-9", "sdf", tmp_path / "h.sdf")
    r = run("export", "--format", "sdf", "--out", str(tmp_path / "h.sdf"))
    assert r.returncode == 2 and "`format`" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "h.sdf").exists()


def test_unwritable_path_is_a_named_error(tmp_path):
    missing = tmp_path / "no" / "such" / "dir" / "h.xml"
    with pytest.raises(dh.ArgumentError, match="`out`.*no/such/dir"):
        export("paper-9", "mjcf", missing)
    r = run("export", "--format", "urdf", "--out", str(tmp_path))
    assert r.returncode == 2 and "`out`" in r.stderr and "Traceback" not in r.stderr


def test_bad_base_and_bad_hand_are_named_errors():
    with pytest.raises(dh.ArgumentError, match="`base`.*fixed, free"):
        dh.HandSpec.preset("paper-9").to_mjcf("floating")
    with pytest.raises(dh.ArgumentError, match="`base`"):
        dh.HandSpec.preset("paper-9").urdf_loops(base="weld")
    with pytest.raises(dh.ArgumentError, match="`base`"):
        export("paper-9", "mjcf", "x.xml", base="weld")
    with pytest.raises(dh.UnknownNameError):
        export("paper-7", "mjcf", "x.xml")


def test_the_sidecar_describes_every_loop_and_tip():
    hand = dh.HandSpec.preset("paper-9")
    loops = json.loads(hand.urdf_loops())
    assert loops["format"] == "deltahands-urdf-loops" and loops["version"] == 1
    assert loops["root_link"] == "world" and loops["palm_link"] == "palm"
    assert np.allclose(loops["mount"]["position"], hand.mount["position"])
    links = {e.get("name") for e in ET.fromstring(hand.to_urdf()).iter("link")}
    for c in loops["loops"]:
        assert c["kind"] == "point" and c["parent_link"] in links and c["child_link"] in links
    assert [f["platform_link"] for f in loops["fingers"]] == [f"finger{k}_platform" for k in range(4)]
    assert np.allclose(loops["fingers"][0]["tip_point"], hand.tip["offset"])
    strokes = [a["range"][1] for a in loops["actuators"]]
    assert np.allclose(strokes, hand.actuator_stroke)


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_pybullet_closes_the_loops_and_reaches_the_fk(tmp_path, base):
    import pybullet as p

    from deltahands.export import PyBulletHand

    hand = dh.HandSpec.preset("paper-9")
    urdf = export(hand, "urdf", tmp_path / "paper-9.urdf", base=base)[0]
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, 0, physicsClientId=client)
        pb = PyBulletHand(urdf, client=client)
        rng = np.random.default_rng(1)
        for a in rng.uniform(0, hand.actuator_stroke, size=(3, hand.num_actuators)):
            pb.set_actuators(a)
            for _ in range(240):  # 1 s at PyBullet's 1/240 s step
                p.stepSimulation(physicsClientId=client)
            err = np.linalg.norm(pb.platform_positions() - hand.fk(a), axis=-1)
            assert err.max() < 0.1e-3, f"{1e3 * err.max():.3f} mm"
        with pytest.raises(dh.ArgumentError, match="`actuators`"):
            pb.set_actuators(np.full(hand.num_actuators, 1.0))
    finally:
        p.disconnect(client)


@pytest.mark.parametrize("name", ["paper-9", "three-finger", "db15-dl55"])
def test_the_urdf_tree_and_sidecar_reproduce_the_fk_with_the_loops_closed(tmp_path, name):
    """PyBullet parses the URDF (a maintained parser) and gives the tree's link frames;
    the sidecar's loops are closed here by Gauss-Newton over each finger's passive joints."""
    import pybullet as p
    from test_export_mujoco import db15_dl55

    hand = db15_dl55() if name == "db15-dl55" else dh.HandSpec.preset(name)
    urdf = export(hand, "urdf", tmp_path / "h.urdf")[0]
    loops = json.loads(sidecar_path(urdf).read_text())
    # Shared carriages follow their actuator through <mimic>, as the sidecar lists them.
    mimic = {
        j.get("name"): j.find("mimic").get("joint")
        for j in ET.parse(urdf).getroot().iter("joint")
        if j.find("mimic") is not None
    }
    for act in loops["actuators"]:
        assert all(mimic[j] == act["joints"][0] for j in act["joints"][1:])
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)
        index, kind = {}, {}
        for j in range(p.getNumJoints(body, physicsClientId=client)):
            info = p.getJointInfo(body, j, physicsClientId=client)
            index[info[1].decode()] = index[info[12].decode()] = j
            kind[info[1].decode()] = info[2]

        def frame(link):
            s = p.getLinkState(body, index[link], computeForwardKinematics=True, physicsClientId=client)
            return np.array(s[4]), np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)

        def point(link, local):
            pos, rot = frame(link)
            return pos + rot @ np.asarray(local)

        def set_joints(names, values):
            for n, v in zip(names, values, strict=False):
                p.resetJointState(body, index[n], float(v), physicsClientId=client)

        stroke = hand.actuator_stroke
        m = hand.num_actuators
        poses = [
            np.zeros(m),
            stroke.copy(),
            stroke * ((np.arange(m) * 7 + 3) % 11) / 10,
            stroke * ((np.arange(m) * 5 + 1) % 9) / 8,
        ]
        _, finger_rot = hand.finger_frames()
        errors = []
        for a in poses:
            for act, v in zip(loops["actuators"], a, strict=False):
                set_joints(act["joints"], [v] * len(act["joints"]))
            fk = hand.fk(a)
            for k in range(hand.num_fingers):
                passive = [n for n, t in kind.items() if n.startswith(f"finger{k}_") and t == p.JOINT_REVOLUTE]
                mine = [c for c in loops["loops"] if c["child_link"] == f"finger{k}_platform"]
                assert len(passive) == 12 and len(mine) == 5

                def residual(q):
                    set_joints(passive, q)  # noqa: B023 (called in this iteration)
                    return np.concatenate(
                        [
                            point(c["parent_link"], c["parent_point"]) - point(c["child_link"], c["child_point"])
                            for c in mine  # noqa: B023
                        ]
                    )

                q = np.zeros(len(passive))
                for _ in range(60):
                    r = residual(q)
                    if np.abs(r).max() < 3e-8:
                        break
                    jac = np.column_stack([(residual(q + 1e-6 * e) - r) / 1e-6 for e in np.eye(len(q))])
                    step = np.linalg.lstsq(jac, -r, rcond=1e-6)[0]  # redundant closures: rank 12 of 15
                    q = q + step * min(1.0, 0.3 / np.abs(step).max())  # at most 0.3 rad a step
                # PyBullet reports link frames in single precision (about 1e-8 m, 1e-7 rad).
                assert np.abs(residual(q)).max() < 1e-7
                palm_pos, palm_rot = frame("palm")
                pos, rot = frame(f"finger{k}_platform")
                errors.append(np.linalg.norm(palm_rot.T @ (pos - palm_pos) - fk[k]))
                assert np.abs(palm_rot.T @ rot - finger_rot[k]).max() < 1e-5
        assert max(errors) < 1e-6, f"{max(errors)} m from the FK"
    finally:
        p.disconnect(client)
