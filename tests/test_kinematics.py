import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import deltahands as dh
from deltahands.kinematics import delta_fk, delta_ik, delta_jacobian

GEOMETRIES = [
    dict(base_radius=db, ee_radius=0.006, link_length=dl, stroke=0.020)
    for db in (0.015, 0.020, 0.025)
    for dl in (0.035, 0.045, 0.055)
]

actuation = st.tuples(*[st.floats(0.0, 0.020, allow_nan=False)] * 3)


@settings(max_examples=300, deadline=None)
@given(a=actuation, g=st.sampled_from(GEOMETRIES))
def test_ik_fk_round_trip(a, g):
    a = np.array(a)
    p = delta_fk(a, **g)
    back, ok = delta_ik(p, **g)
    assert ok
    np.testing.assert_allclose(back, a, atol=1e-9, rtol=0)
    np.testing.assert_allclose(delta_fk(back, **g), p, atol=1e-9, rtol=0)


def test_batched_over_leading_dimensions():
    g = GEOMETRIES[4]
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 0.02, size=(5, 7, 3))
    p = delta_fk(a, **g)
    assert p.shape == (5, 7, 3) and p.dtype == np.float64
    back, ok = delta_ik(p, **g)
    assert back.shape == (5, 7, 3) and ok.shape == (5, 7) and ok.all()
    np.testing.assert_allclose(back, a, atol=1e-9)
    # Each entry equals the unbatched call.
    np.testing.assert_array_equal(p[2, 3], delta_fk(a[2, 3], **g))


def test_jacobian_matches_finite_differences():
    g = GEOMETRIES[4]
    a = np.array([0.004, 0.011, 0.017])
    j = delta_jacobian(a, **g)
    h = 1e-7
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        col = (delta_fk(a + e, **g) - delta_fk(a - e, **g)) / (2 * h)
        np.testing.assert_allclose(col, j[:, i], atol=1e-6)


def test_out_of_reach_points_are_flagged():
    _, ok = delta_ik([[0, 0, 0.030], [0, 0, 0.070], [0.05, 0, 0.05], [0, 0, 0.05]], **GEOMETRIES[4])
    assert ok.tolist() == [False, False, False, True]


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: delta_fk([0, 0], **GEOMETRIES[0]), "`a`"),
        (lambda: delta_fk([0, 0, np.nan], **GEOMETRIES[0]), "`a`"),
        (lambda: delta_fk([0, 0, 0.5], **GEOMETRIES[0]), "stroke"),
        (lambda: delta_fk(["x", "y", "z"], **GEOMETRIES[0]), "`a`"),
        (lambda: delta_ik([0, 0, np.inf], **GEOMETRIES[0]), "`p`"),
        (lambda: delta_fk([0, 0, 0], 0.02, 0.006, 0.010), "link_length"),
        (lambda: delta_fk([0, 0, 0], 0.02, 0.03, 0.045), "ee_radius"),
        (lambda: delta_fk([0, 0, 0], -0.02, 0.006, 0.045), "base_radius"),
    ],
)
def test_bad_input_raises_a_named_error(call, name):
    with pytest.raises(dh.DeltaHandsError, match=name) as info:
        call()
    assert isinstance(info.value, ValueError)


def test_paper_finger_workspace():
    from deltahands.workspace import finger_workspace

    p = finger_workspace(0.020, 0.045, resolution=41)
    size = (p.max(0) - p.min(0)) * 1e3
    assert abs(size[0] - 54) < 1.5 and abs(size[1] - 57) < 1.5
    assert 24.0 <= size[2] <= 25.0
