"""Design-space property tests (issue: reliability): random hand designs, not just the
presets, either build and step every task without a physics error or are refused up front
with a `ConfigError` that names the field.

A few dozen specs with a fixed seed run here; `python -m deltahands.tools.design_space --specs N`
is the long mode (docs/reliability.md has its figures)."""

import re

import gymnasium as gym
import pytest

import deltahands as dh
from deltahands import tasks
from deltahands.tools import design_space as ds

SEED = 20261220
SPECS = 40
#: Random-action env steps per spec and case, as in the long mode.
STEPS = 1000


@pytest.fixture(scope="module")
def results():
    return ds.run(SPECS, seed=SEED, steps=STEPS, log=None)


def test_the_generator_covers_the_design_space():
    import numpy as np

    rng = np.random.default_rng(SEED)
    fingers, shared, overrides, parsed, refused = set(), 0, 0, 0, 0
    for i in range(200):
        text = ds.random_spec(rng, name=f"g{i}")
        try:
            spec = dh.HandSpec.from_toml(text)
        except dh.ConfigError as e:
            refused += 1
            assert re.match(r"invalid configuration: [a-z_\[\]0-9.]+: ", str(e)), str(e)
            continue
        parsed += 1
        fingers.add(spec.num_fingers)
        shared += spec.num_actuators < 3 * spec.num_fingers
        overrides += "[fingers.geometry]" in text
    assert fingers == {1, 2, 3, 4, 5, 6}
    assert shared > 20 and overrides > 20
    # Some draws are invalid on purpose (overlapping bases), most are not.
    assert 10 < refused < parsed


def test_every_spec_steps_every_task_or_is_refused_with_a_named_field(results):
    bad = [r for r in results if r["outcome"] not in ("ok", "refused")]
    assert not bad, "\n\n".join(
        f"spec {r['spec']} on {r['task']}: {r['outcome']}: {r['detail']}\n{r.get('toml', '')}" for r in bad
    )
    for r in results:
        if r["outcome"] == "refused":
            assert re.match(r"invalid configuration: [a-z_\[\]0-9.]+: ", r["detail"]), r


def test_each_case_steps_a_real_share_of_the_designs(results):
    # A property that holds because everything is refused would test nothing.
    expected = {ds.label(t, kw) for t, kw in ds.cases(tasks.names())}
    assert {r["task"] for r in results} == expected
    for case in expected:
        rs = [r for r in results if r["task"] == case]
        assert len(rs) == SPECS
        ok = sum(r["outcome"] == "ok" for r in rs)
        floor = 2 if case == "cube" else SPECS // 3
        assert ok >= floor, (case, ok, [r["detail"] for r in rs if r["outcome"] == "refused"])


def test_a_hand_too_weak_for_the_cube_start_grasp_is_refused_and_can_start_from_the_table():
    two = dh.HandSpec.preset("two-finger")
    with pytest.raises(dh.ConfigError, match=r"hand: this hand does not hold the cube"):
        gym.make("DeltaHands/CubeReposition-v0", hand=two)
    assert ds.check_spec(two.to_toml(), "cube", steps=100, start="table")["outcome"] == "ok"


def test_an_error_that_is_not_a_refusal_is_reported_as_a_failure():
    # Only a ConfigError counts as a refusal; any other exception at construction (here an
    # ArgumentError for an unknown argument) is a finding, so the property can fail.
    text = dh.HandSpec.preset("paper-9").to_toml()
    r = ds.check_spec(text, "cap", steps=10, no_such_argument=1)
    assert r["outcome"] == "failure" and "ArgumentError" in r["detail"]
