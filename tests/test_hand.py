import pickle

import numpy as np
import pytest

import deltahands as dh

PRESETS = dh.HandSpec.presets()
PAPER = ["paper-12", "paper-9", "paper-5"]


def test_presets_are_the_documented_ones():
    assert set(PRESETS) == {"paper-12", "paper-9", "paper-5", "one-finger", "two-finger", "three-finger", "six-finger"}
    assert [dh.HandSpec.preset(p).num_actuators for p in PAPER] == [12, 9, 5]
    assert [dh.HandSpec.preset(p).num_fingers for p in ["one-finger", "two-finger", "three-finger", "six-finger"]] == [
        1,
        2,
        3,
        6,
    ]


def test_paper9_projection_equals_the_papers_p():
    p = dh.HandSpec.preset("paper-9").projection
    perm = [0, 3, 6, 9] + [3 * k + i for k in range(4) for i in (1, 2)]
    paper = np.zeros((9, 12))
    paper[0, :4] = 0.25
    paper[1:, 4:] = np.eye(8)
    np.testing.assert_allclose(p[:, perm], paper, atol=1e-12)


def test_paper5_incidence():
    h = dh.HandSpec.preset("paper-5")
    assert h.num_actuators == 5
    assert [a + 1 for a in h.topology[0]] == [1, 5, 2]  # D1: {A1, A5, A2}
    c = h.coupling
    fingers_of = [sorted({r // 3 for r in np.nonzero(c[:, a])[0]}) for a in range(5)]
    assert fingers_of[0] == [0, 1, 2, 3]
    assert all(len(f) == 2 for f in fingers_of[1:])


@pytest.mark.parametrize("name", PRESETS)
def test_coupling_rank_and_p_c_identity(name):
    h = dh.HandSpec.preset(name)
    c = h.coupling
    assert c.shape == (3 * h.num_fingers, h.num_actuators)
    assert np.linalg.matrix_rank(c) == h.num_actuators
    np.testing.assert_allclose(h.projection @ c, np.eye(h.num_actuators), atol=1e-12)


@pytest.mark.parametrize("name", PRESETS)
def test_toml_round_trip_and_pickle(name, tmp_path):
    h = dh.HandSpec.preset(name)
    assert dh.HandSpec.from_toml(h.to_toml()) == h
    path = tmp_path / "hand.toml"
    path.write_text(h.to_toml())
    assert dh.HandSpec.from_toml(path) == h
    assert dh.HandSpec.from_toml(str(path)) == h
    assert pickle.loads(pickle.dumps(h)) == h


@pytest.mark.parametrize("name", PRESETS)
def test_hand_fk_ik_round_trip(name):
    h = dh.HandSpec.preset(name)
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 0.02, size=(64, h.num_actuators))
    tips = h.fk(a)
    assert tips.shape == (64, h.num_fingers, 3)
    back, ok = h.ik(tips)
    assert ok.shape == (64, h.num_fingers) and ok.all()
    np.testing.assert_allclose(back, a, atol=1e-9)


def test_ik_of_a_coupled_hand_projects_and_clamps():
    h = dh.HandSpec.preset("paper-9")
    tips = h.fk(np.full(9, 0.01))
    # Ask the four fingers for different inner-leg actuations: the centre actuator gets
    # their average (paper equation 1).
    p12 = dh.HandSpec.preset("paper-12")
    a12 = np.full(12, 0.01)
    a12[[0, 3, 6, 9]] = [0.004, 0.008, 0.012, 0.016]
    targets = p12.fk(a12)
    a9, ok = h.ik(targets)
    assert ok.all()
    assert abs(a9[0] - 0.010) < 1e-9
    # Out-of-reach targets are clamped into the stroke and flagged.
    far, ok = h.ik(tips + np.array([0, 0, 0.05]))
    assert not ok.any() and (far >= 0).all() and (far <= 0.02).all()


def test_paper_hands_span_124_mm():
    for name in PAPER:
        ws = dh.HandSpec.preset(name).workspace(41)
        np.testing.assert_allclose(ws["direction_extents"] * 1e3, 124.1, atol=1.0)
        assert 24.0 <= (ws["hand_max"][2] - ws["hand_min"][2]) * 1e3 <= 25.0


def in_section(section, old, new):
    """Edit `old` to `new` in the first occurrence after the `[section]` header."""

    def edit(text):
        head = text.index(f"[{section}]")
        return text[:head] + text[head:].replace(old, new, 1)

    return edit


INVALID = [
    ("geometry.link_length", lambda t: t.replace("link_length = 0.045", "link_length = -0.045", 1)),
    ("geometry.base_radius", lambda t: t.replace("base_radius = 0.02", "base_radius = 0.0", 1)),
    ("geometry.stroke", lambda t: t.replace("stroke = 0.02", "stroke = nan", 1)),
    ("tip.radius", in_section("tip", "radius = 0.006", "radius = -1.0")),
    ("num_actuators", lambda t: t.replace("num_actuators = 9", "num_actuators = 40")),
    ("layout.radius", in_section("layout", "radius = 0.035", "radius = -0.035")),
    ("fingers[0].actuators", lambda t: t.replace("actuators = [0, 1, 2]", "actuators = [0, 1, 99]")),
    ("fingers[1].actuators", lambda t: t.replace("actuators = [0, 3, 4]", "actuators = [0, 3, 3]")),
    ("colour", lambda t: t.replace("[tip]", "[tip]\ncolour = 1")),
    ("num_actuators", lambda t: t.replace("num_actuators = 9\n", "")),
]


@pytest.mark.parametrize("field, edit", INVALID, ids=[f for f, _ in INVALID])
def test_invalid_fields_raise_config_error_naming_them(field, edit):
    text = dh.HandSpec.preset("paper-9").to_toml()
    bad = edit(text)
    assert bad != text, "the edit must change the spec"
    with pytest.raises(dh.ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        dh.HandSpec.from_toml(bad)


def test_all_problems_reported_at_once():
    text = dh.HandSpec.preset("paper-9").to_toml()
    text = in_section("tip", "radius = 0.006", "radius = 0.0")(
        text.replace("link_length = 0.045", "link_length = -1.0", 1)
    )
    with pytest.raises(dh.ConfigError) as info:
        dh.HandSpec.from_toml(text)
    assert "geometry.link_length" in str(info.value) and "tip.radius" in str(info.value)


def test_unknown_preset_and_missing_file():
    with pytest.raises(dh.UnknownNameError, match="paper-12"):
        dh.HandSpec.preset("paper-7")
    with pytest.raises(dh.ConfigError, match="nope.toml"):
        dh.HandSpec.from_toml("nope.toml")


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda h: h.fk(np.zeros(8)), "actuators"),
        (lambda h: h.fk(np.full(9, 0.03)), "actuators"),
        (lambda h: h.fk(np.array([np.nan] * 9)), "actuators"),
        (lambda h: h.fk([None] * 9), "actuators"),
        (lambda h: h.ik(np.zeros((3, 3))), "tips"),
        (lambda h: h.workspace(1), "resolution"),
    ],
)
def test_bad_call_arguments(call, name):
    h = dh.HandSpec.preset("paper-9")
    with pytest.raises(dh.ArgumentError, match=name):
        call(h)
    assert h.fk(np.zeros(9)).shape == (4, 3)  # still usable


def test_inner_leg_faces_the_palm_centre():
    h = dh.HandSpec.preset("paper-12")
    home = h.fk(np.zeros(12))
    for k in range(4):
        a = np.zeros(12)
        a[3 * k] = 0.01
        assert np.linalg.norm(h.fk(a)[k, :2]) > np.linalg.norm(home[k, :2]) + 0.002


def test_tip_offset_points_inward():
    h = dh.HandSpec.preset("paper-9")
    a = np.full(9, 0.01)
    plat, tip = h.fk(a), h.fk(a, with_tip=True)
    assert (np.linalg.norm(tip[:, :2], axis=1) < np.linalg.norm(plat[:, :2], axis=1)).all()
    assert (tip[:, 2] > plat[:, 2]).all()
