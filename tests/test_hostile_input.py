"""Hostile input: tampered states, extreme configs and hand files, odd paths and actions.

Each case of the hostile-input issue raises a `ConfigError` or `ArgumentError` naming its
field, or is handled as documented (docs/reliability.md, "Threat model"). The Rust side has
the full lists (crates/deltahands-sim/tests/hostile_input.rs); this file
checks them through the Python API, with a fixed-seed hypothesis fuzz of the state decoder.
"""

import os
import time

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import deltahands as dh
from deltahands.envs import ENV_IDS


def fnv1a(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def reseal(b: bytes) -> bytes:
    """A state with its checksum recomputed (a crafted state, not a corrupted one)."""
    body = b[:-8]
    return body + fnv1a(body).to_bytes(8, "little")


@pytest.fixture(scope="module", params=ENV_IDS)
def env_and_state(request):
    env = gym.make(request.param, disable_env_checker=True)
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    state = env.unwrapped.get_state()
    yield env, state
    env.close()


def test_trailing_bytes_and_changed_bytes_are_refused_and_change_nothing(env_and_state):
    env, state = env_and_state
    env.unwrapped.set_state(state)
    for bad in [state + b"\0", state[:-1], state[:100] + bytes([state[100] ^ 1]) + state[101:], b"", b"DHST"]:
        with pytest.raises(dh.ArgumentError, match="state"):
            env.unwrapped.set_state(bad)
        assert env.unwrapped.get_state() == state
    with pytest.raises(dh.ArgumentError, match="after its end"):
        env.unwrapped.set_state(reseal(state[:-8] + b"junk" + state[-8:]))


def test_a_generator_of_states_is_an_argument_error():
    venv = gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    states = [venv.unwrapped.get_state(i) if hasattr(venv.unwrapped, "get_state") else None for i in range(2)]
    with pytest.raises(dh.ArgumentError, match="state"):
        venv.reset(options={"state": (s for s in states)})
    venv.close()


@seed(0)
@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(
    edits=st.lists(
        st.tuples(
            st.floats(0, 1, exclude_max=True),
            st.sampled_from(
                [
                    b"\xff\xff\xff\xff\xff",
                    b"\x00\x00\xc0\x7f",
                    b"\x00\x00\x80\x7f",
                    b"\x7f\x7f\xff\xff",
                    b"\x01",
                    b"\x00",
                ]
            ),
        ),
        min_size=1,
        max_size=3,
    ),
    sealed=st.booleans(),
)
def test_mutated_states_are_refused_or_restore_finitely(env_and_state, edits, sealed):
    env, state = env_and_state
    env.unwrapped.set_state(state)
    b = bytearray(state)
    for at, chunk in edits:
        i = int(at * (len(b) - 8))
        b[i : i + len(chunk)] = chunk
    b = bytes(b)
    if sealed:
        b = reseal(b)
    try:
        obs = env.unwrapped.set_state(b)
    except dh.ArgumentError as e:
        assert "state" in str(e)
        assert env.unwrapped.get_state() == state
        return
    assert np.isfinite(obs).all()
    obs, reward, *_ = env.step(env.action_space.sample())
    assert np.isfinite(obs).all() and np.isfinite(reward)


@pytest.mark.parametrize(
    "env_id, cfg, field",
    [
        ("DeltaHands/CubeReposition-v0", {"control_dt": 1e9}, "control_dt"),
        ("DeltaHands/CubeReposition-v0", {"physics": {"schedule": {"dt": 1e-7}}}, "physics.schedule.dt"),
        ("DeltaHands/CubeReposition-v0", {"goal_yaw": -1}, "goal_yaw"),
        ("DeltaHands/CubeReposition-v0", {"goal_height": -1}, "goal_height"),
        ("DeltaHands/CubeReposition-v0", {"reward": {"position": 1e300}}, "reward.position"),
        ("DeltaHands/CapTwist-v0", {"reward": {"clip": -1}}, "reward.clip"),
        ("DeltaHands/CapTwist-v0", {"cap": {"radius": 1e300}}, "cap.radius"),
        ("DeltaHands/ClothFold-v0", {"cloth": {"substep": 0}}, "cloth.substep"),
        ("DeltaHands/ClothFold-v0", {"cloth": {"substep": 1e-9}}, "cloth.substep"),
        ("DeltaHands/ClothFold-v0", {"cloth": {"iterations": 1000000}}, "cloth.iterations"),
        ("DeltaHands/ClothFold-v0", {"reward": {"fold": 1e300}}, "reward.fold"),
        ("DeltaHands/CableArrange-v0", {"cable": {"substep": 1e-9}}, "cable.substep"),
        ("DeltaHands/CableArrange-v0", {"cable": {"length": -1}}, "cable.length"),
        ("DeltaHands/CableArrange-v0", {"cable": {"length": 0}}, "cable.length"),
        ("DeltaHands/CableArrange-v0", {"cable": {"tip_friction": [-1, -1]}}, "cable.tip_friction"),
    ],
)
def test_extreme_task_configs_are_config_errors(env_id, cfg, field):
    start = time.monotonic()
    with pytest.raises(dh.ConfigError, match=field.replace(".", r"\.")):
        gym.make(env_id, task_config=cfg, disable_env_checker=True)
    assert time.monotonic() - start < 10


def _paper9():
    return dh.HandSpec.preset("paper-9").to_toml()


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("num_actuators = 9", "num_actuators = 9223372036854775807", "num_actuators"),
        ("stroke = 0.02", "stroke = 1e300", "stroke"),
        ("link_length = 0.045", "link_length = 1e300", "link_length"),
        ("radius = 0.035", "radius = 1e300", "layout.radius"),
        ("radius = 0.035", "radius = 1e6", "layout.radius"),
        ("offset = [0.0, -0.003, 0.012]", "offset = [0.0, -0.003, 1e300]", "tip.offset"),
        ("offset = [0.0, -0.003, 0.012]", "offset = [0.0, -0.003, 0.012, 7.0]", "tip.offset"),
    ],
)
def test_extreme_hand_tomls_are_config_errors(old, new, field):
    text = _paper9()
    assert old in text
    with pytest.raises(dh.ConfigError, match=field):
        dh.HandSpec.from_toml_str(text.replace(old, new, 1))


@pytest.mark.parametrize("n", [7, 3000, 5000])
def test_many_fingers_are_refused_fast_with_a_short_message(n):
    text = _paper9() + "\n[[fingers]]\nangle = 0.0\nactuators = [0, 1, 2]\n" * n
    start = time.monotonic()
    with pytest.raises(dh.ConfigError) as e:
        dh.HandSpec.from_toml_str(text)
    assert time.monotonic() - start < 1 and len(str(e.value)) < 400


def test_hand_paths_are_regular_small_files_and_errors_echo_nothing(tmp_path):
    fifo = tmp_path / "hand.toml"
    os.mkfifo(fifo)
    with pytest.raises(dh.ConfigError, match="regular file"):
        dh.HandSpec.from_toml(fifo)
    with pytest.raises(dh.ConfigError, match="regular file"):
        dh.HandSpec.from_toml("/dev/zero")
    secret = tmp_path / "passwd"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n")
    with pytest.raises(dh.ConfigError) as e:
        dh.HandSpec.from_toml(secret)
    assert "root:x" not in str(e.value)
    big = tmp_path / "big.toml"
    big.write_text("#" * 100_000)
    with pytest.raises(dh.ConfigError, match="bytes"):
        dh.HandSpec.from_toml(big)


def test_a_path_with_an_equals_sign_is_a_path_and_toml_text_has_its_own_constructor(tmp_path):
    h = dh.HandSpec.preset("paper-9")
    p = tmp_path / "a=b.toml"
    p.write_text(h.to_toml())
    assert dh.HandSpec.from_toml(str(p)) == h
    assert dh.hands.resolve_hand(str(p)) == h
    assert dh.HandSpec.from_toml_str(h.to_toml()) == h
    assert dh.hands.resolve_hand(h.to_toml()) == h
    with pytest.raises(dh.ConfigError):
        dh.HandSpec.from_toml("name=1")  # a path that does not exist, not TOML text
    env = gym.make("DeltaHands/CubeReposition-v0", hand=str(p), disable_env_checker=True)
    env.close()


def test_finite_actions_beyond_the_box_are_clipped_and_non_finite_refused():
    env = gym.make("DeltaHands/CubeReposition-v0", disable_env_checker=True)
    env.reset(seed=0)
    s = env.unwrapped.get_state()
    big = np.full(env.action_space.shape, 1e300)
    obs_big, *_ = env.step(big)
    env.unwrapped.set_state(s)
    obs_one, *_ = env.step(np.ones(env.action_space.shape, np.float32))
    assert np.array_equal(obs_big, obs_one)
    for bad in [np.nan, np.inf, -np.inf]:
        with pytest.raises(dh.ArgumentError, match="finite"):
            env.step(np.full(env.action_space.shape, bad))
    env.close()
