"""The MJCF export checked in MuJoCo: the closed loops reproduce our closed-form FK, the
couplings move the carriages the coupling matrix says, and nothing warns.

Each hand gets 125 seeded random actuator vectors within the stroke; each vector starts
from the model's rest pose and runs 3 s with gravity off at a 10 ms step (the model's own
step is 2 ms; the servo and the links settle in about 1 s either way, and one check runs
at 2 ms too).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import deltahands as dh  # noqa: E402

VECTORS = 125
SECONDS = 3.0
STEP = 0.01
FK_TOL = 0.5e-3  # m
CARRIAGE_TOL = 0.1e-3  # m


def db15_dl55():
    """A non-paper geometry: D_b = 15 mm, D_l = 55 mm, on the paper-9 topology."""
    toml = dh.HandSpec.preset("paper-9").to_toml()
    toml = toml.replace("base_radius = 0.02\n", "base_radius = 0.015\n").replace(
        "link_length = 0.045\n", "link_length = 0.055\n"
    )
    hand = dh.HandSpec.from_toml(toml.replace('name = "paper-9"', 'name = "db15-dl55"'))
    assert hand.geometry(0)["base_radius"] == 0.015 and hand.geometry(0)["link_length"] == 0.055
    return hand


HANDS = {
    "paper-12": lambda: dh.HandSpec.preset("paper-12"),
    "paper-9": lambda: dh.HandSpec.preset("paper-9"),
    "paper-5": lambda: dh.HandSpec.preset("paper-5"),
    "three-finger": lambda: dh.HandSpec.preset("three-finger"),
    "db15-dl55": db15_dl55,
}


def settle(hand, actuators, base="fixed", step=STEP, seconds=SECONDS):
    """Run each actuator vector from rest; platform centres and finger-frame rotations in
    the palm frame, carriage positions, and the summed warning counters."""
    model = mujoco.MjModel.from_xml_string(hand.to_mjcf(base))
    model.opt.gravity[:] = 0.0
    model.opt.timestep = step
    data = mujoco.MjData(model)
    n = hand.num_fingers
    platforms = [model.body(f"finger{k}_platform").id for k in range(n)]
    palm = model.body("palm").id
    slides = [model.joint(f"finger{k}_slide{i}").qposadr[0] for k in range(n) for i in range(3)]
    assert [model.actuator(j).name for j in range(model.nu)] == [f"actuator{j}" for j in range(hand.num_actuators)]
    out_p = np.zeros((len(actuators), n, 3))
    out_r = np.zeros((len(actuators), n, 3, 3))
    out_q = np.zeros((len(actuators), 3 * n))
    warnings = 0
    for v, a in enumerate(actuators):
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = a
        mujoco.mj_step(model, data, nstep=int(round(seconds / step)))
        rot = data.xmat[palm].reshape(3, 3)
        out_p[v] = (data.xpos[platforms] - data.xpos[palm]) @ rot
        out_r[v] = rot.T @ data.xmat[platforms].reshape(n, 3, 3)
        out_q[v] = data.qpos[slides]
        warnings += sum(w.number for w in data.warning)
    return out_p, out_r, out_q, warnings


def random_actuators(hand, count=VECTORS, seed=24):
    return np.random.default_rng(seed).uniform(0.0, hand.actuator_stroke, size=(count, hand.num_actuators))


@pytest.mark.parametrize("name", HANDS)
def test_mjcf_platforms_match_the_fk_and_nothing_warns(name):
    hand = HANDS[name]()
    a = random_actuators(hand)
    p, r, q, warnings = settle(hand, a)
    err = np.linalg.norm(p - hand.fk(a), axis=-1)
    assert err.max() < FK_TOL, f"{name}: platform {1e3 * err.max():.3f} mm from the FK"
    assert warnings == 0
    # The carriages sit where the coupling matrix puts them.
    assert np.abs(q - a @ hand.coupling.T).max() < CARRIAGE_TOL
    # The parallelograms keep each platform parallel to the palm (the finger frame's axes).
    _, frames = hand.finger_frames()
    assert np.abs(r - frames).max() < 1e-3


@pytest.mark.parametrize("name", ["paper-9", "paper-5"])
def test_each_shared_actuator_moves_exactly_the_carriages_of_its_column(name):
    hand = HANDS[name]()
    stroke = hand.actuator_stroke
    rest = 0.5 * stroke
    vectors = [rest] + [np.where(np.arange(hand.num_actuators) == j, stroke, rest) for j in range(hand.num_actuators)]
    _, _, q, warnings = settle(hand, np.array(vectors))
    moved = q[1:] - q[0]
    expected = (hand.coupling * (0.5 * stroke)).T
    assert np.abs(moved - expected).max() < CARRIAGE_TOL
    assert warnings == 0


def test_a_free_base_hand_matches_the_fk_in_the_palm_frame():
    hand = dh.HandSpec.preset("three-finger")
    a = random_actuators(hand, count=10, seed=3)
    p, _, _, warnings = settle(hand, a, base="free")
    assert np.linalg.norm(p - hand.fk(a), axis=-1).max() < FK_TOL
    assert warnings == 0


def test_the_model_settles_at_its_own_timestep_too():
    hand = dh.HandSpec.preset("paper-9")
    a = random_actuators(hand, count=8, seed=5)
    model = mujoco.MjModel.from_xml_string(hand.to_mjcf())
    p, _, _, warnings = settle(hand, a, step=model.opt.timestep)
    assert np.linalg.norm(p - hand.fk(a), axis=-1).max() < FK_TOL
    assert warnings == 0


def test_the_mount_pose_places_the_palm():
    hand = dh.HandSpec.preset("paper-9")
    model = mujoco.MjModel.from_xml_string(hand.to_mjcf())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    palm = model.body("palm").id
    assert np.allclose(data.xpos[palm], hand.mount["position"])
    # The default mount is palm down: the hand's z (toward the fingertips) is world -z.
    assert np.allclose(data.xmat[palm].reshape(3, 3)[:, 2], [0.0, 0.0, -1.0])
    # Every body that moves has mass; the whole hand weighs a few hundred grams.
    assert 0.15 < model.body_subtreemass[palm] < 0.43


def test_render_writes_a_picture(tmp_path):
    from deltahands.export import render_mjcf

    path = tmp_path / "hand.png"
    img = render_mjcf(dh.HandSpec.preset("paper-9").to_mjcf(), path, width=320, height=240)
    assert img.shape == (240, 320, 3) and path.stat().st_size > 5_000
    # Not a blank frame: the hand's orange tips and blue links are in it.
    assert img.std() > 10
