import numpy as np
import pytest

import deltahands as dh


@pytest.mark.parametrize("hand", ["paper-12", "paper-9", "paper-5"])
@pytest.mark.parametrize("name", dh.synergies.names())
def test_named_synergies(hand, name):
    h = dh.HandSpec.preset(hand)
    s = dh.Synergy(name, h)
    assert s.latent_dim == dh.synergies.latent_size(name) == len(s.dims)
    z = np.zeros((2, s.latent_dim))
    t = s.targets(z)
    assert t.shape == (2, 4, 3)
    _, ok = h.ik(t)
    assert ok.all()
    a = s.actuators(z)
    assert a.shape == (2, h.num_actuators)
    for _, lo, hi, _ in s.dims:
        assert lo < hi


def test_square_keeps_a_square():
    s = dh.Synergy("square", dh.HandSpec.preset("paper-9"))
    t = s.targets(np.array([0.3, -0.2, 0.5, 0.1]))
    centre = t[:, :2].mean(0)
    d = np.linalg.norm(t[:, :2] - centre, axis=1)
    np.testing.assert_allclose(d, d[0])
    np.testing.assert_allclose(t[:, 2], t[0, 2])
    side = np.linalg.norm(t[0, :2] - t[1, :2])
    np.testing.assert_allclose(side, d[0] * np.sqrt(2))


def test_circle_twist_changes_angle_not_radius():
    s = dh.Synergy("circle", dh.HandSpec.preset("paper-12"))
    a, b = s.targets(np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(np.linalg.norm(a[:, :2], axis=1), np.linalg.norm(b[:, :2], axis=1))
    ang = np.arctan2(b[:, 1], b[:, 0]) - np.arctan2(a[:, 1], a[:, 0])
    np.testing.assert_allclose(np.mod(ang, 2 * np.pi), s.dims[1][2])


def test_linear_synergy_is_the_papers_s_x():
    h = dh.HandSpec.preset("paper-9")
    home = h.fk(np.full(9, 0.01)).reshape(-1)
    s = dh.Synergy.linear(h, np.eye(12) * 0.002, home)
    np.testing.assert_allclose(s.targets(np.zeros(12)).reshape(-1), home)
    with pytest.raises(dh.ArgumentError, match="S"):
        dh.Synergy.linear(h, np.eye(11), home)


def test_synergy_errors():
    h = dh.HandSpec.preset("paper-9")
    with pytest.raises(dh.UnknownNameError, match="circle"):
        dh.Synergy("triangle", h)
    s = dh.Synergy("circle", h)
    with pytest.raises(dh.ArgumentError, match="latent"):
        s.targets(np.array([0.0, 2.0, 0.0]))
    with pytest.raises(dh.ArgumentError, match="z"):
        s.targets(np.zeros(4))
