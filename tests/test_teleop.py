"""`deltahands.teleop`: operator fingertips to actuators, A = P IK(S X)."""

import numpy as np
import pytest

import deltahands as dh
from deltahands import teleop

HANDS = ["paper-12", "paper-9", "paper-5"]


@pytest.mark.parametrize("hand", HANDS)
@pytest.mark.parametrize("name", ["square", "circle", "circle_xy"])
def test_a_synergys_own_targets_give_back_its_latent_and_actuators(hand, name):
    spec = dh.HandSpec.preset(hand)
    s = dh.Synergy(name, spec)
    rng = np.random.default_rng(0)
    for _ in range(5):
        z = rng.uniform(-0.9, 0.9, s.latent_dim)
        X = s.targets(z)
        np.testing.assert_allclose(teleop.latent(X, name, spec), z, atol=1e-9)
        np.testing.assert_allclose(teleop.retarget(X.reshape(-1), f"synergy:{name}", spec), s.actuators(z), atol=1e-12)


def test_the_operator_frame_takes_tracker_points_into_the_hand_frame():
    spec = dh.HandSpec.preset("paper-9")
    s = dh.Synergy("circle", spec)
    z = np.array([0.3, -0.4, 0.2])
    X = s.targets(z)
    # A tracker in world axes above a palm-down hand, twice the hand's size, offset.
    origin = np.array([0.1, -0.05, 0.3])
    tracker = origin + 2.0 * X * [1.0, -1.0, -1.0]
    frame = teleop.OperatorFrame(rotation=np.diag([1.0, -1.0, -1.0]), origin=origin, scale=0.5)
    np.testing.assert_allclose(teleop.latent(tracker, "circle", spec, frame=frame), z, atol=1e-9)
    np.testing.assert_allclose(teleop.OperatorFrame.palm_down().rotation, frame.rotation)


def test_two_operator_fingers_drive_four_with_a_reference_pose():
    # The paper's operator: a thumb and an index finger; the twist is their turn from the
    # neutral pose, the spread their distance from the centroid.
    spec = dh.HandSpec.preset("paper-9")
    s = dh.Synergy("circle", spec)
    lo, hi = s.dims[0][1], s.dims[0][2]
    r = 0.5 * (lo + hi)
    h = 0.5 * (s.dims[2][1] + s.dims[2][2])
    ref = np.array([[r, 0, h], [-r, 0, h]])
    turn = 0.2
    c, sn = np.cos(turn), np.sin(turn)
    X = ref @ np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]]).T
    z = teleop.latent(X, "circle", spec, reference=ref)
    np.testing.assert_allclose(z, [0.0, turn / s.dims[1][2], 0.0], atol=1e-9)
    with pytest.raises(dh.ArgumentError, match="reference"):
        teleop.latent(X, "circle", spec)
    # square has no twist: any number of fingers, no reference needed.
    assert teleop.latent(X, "square", spec).shape == (4,)


def test_without_a_synergy_the_points_are_the_platform_targets():
    spec = dh.HandSpec.preset("paper-9")
    a = np.linspace(0.004, 0.016, 9)
    np.testing.assert_allclose(teleop.retarget(spec.fk(a), None, spec), a, atol=1e-9)
    with pytest.raises(dh.ArgumentError, match="one target per finger"):
        teleop.retarget(np.zeros((2, 3)), None, spec)


def test_a_linear_synergy_is_the_papers_s_x():
    spec = dh.HandSpec.preset("paper-9")
    a = np.full(9, 0.01)
    tips = spec.fk(a)
    # S maps 2 operator points (6 coordinates) to 4 platform targets: each hand finger
    # follows one operator finger, offset to the finger's rest target.
    S = np.zeros((12, 6))
    for k in range(4):
        S[3 * k : 3 * k + 3, 3 * (k % 2) : 3 * (k % 2) + 3] = np.eye(3)
    lin = dh.Synergy.linear(spec, S, tips.reshape(-1))
    np.testing.assert_allclose(teleop.retarget(np.zeros(6), lin, spec), a, atol=1e-9)
    with pytest.raises(dh.ArgumentError, match="6 coordinates"):
        teleop.retarget(np.zeros(9), lin, spec)


def test_fit_latent_inverts_a_synergys_actuators():
    spec = dh.HandSpec.preset("paper-9")
    for name in ("square", "circle", "circle_xy"):
        s = dh.Synergy(name, spec)
        z = np.random.default_rng(1).uniform(-0.8, 0.8, s.latent_dim)
        zf = teleop.fit_latent(s.actuators(z), name, spec)
        np.testing.assert_allclose(s.actuators(zf), s.actuators(z), atol=1e-6)


def test_bad_input_names_the_argument():
    spec = dh.HandSpec.preset("paper-9")
    with pytest.raises(dh.ArgumentError, match="argument `X`"):
        teleop.retarget(np.zeros(5), "square", spec)
    with pytest.raises(dh.ArgumentError, match="finite"):
        teleop.retarget(np.full(12, np.nan), "square", spec)
    with pytest.raises(dh.UnknownNameError, match="circle"):
        teleop.retarget(np.zeros(12), "sqare", spec)
    with pytest.raises(dh.ArgumentError, match="argument `synergy`"):
        teleop.retarget(np.zeros(12), 3, spec)
    with pytest.raises(dh.ArgumentError, match="rotation"):
        teleop.retarget(np.zeros(12), "square", spec, frame=teleop.OperatorFrame(rotation=np.eye(2)))
