"""The cable task's own checks: the scripted straightening succeeds, the start shapes are
seeded, loose and what their names say, the goal shape's level works, a resting cable stays
put, a squeezing pair lifts it and opening lets go, bad arguments raise. The cable's
physics (stretch, drag, self-collision, nothing caught from a distance, physics errors) is
checked in Rust: `cargo test -p deltahands-sim --test cable`."""

import gymnasium as gym
import numpy as np
import pytest

import deltahands as dh
from deltahands.policies import CableScriptedPolicy, evaluate_cable_scripted

ENV = "DeltaHands/CableArrange-v0"


def _particles(env):
    return np.asarray(env.unwrapped.task_state()["particles"])


def test_scripted_straightening_reaches_08_in_at_least_7_of_10_seeds():
    # Measured on 100 seeds (1000 to 1099): 87% (docs/cable.md); 7 of these 10.
    r = evaluate_cable_scripted("paper-9", episodes=10, seed=1000)
    assert r["success"] >= 0.7, r
    assert r["max_steps"] <= dh.tasks.get("cable").time_limit(), r


@pytest.mark.parametrize("start", ["s", "hook", "u"])
def test_starts_are_seeded_loose_and_within_reach(start):
    env = gym.make(ENV, start=start)
    ends = []
    for seed in range(12):
        env.reset(seed=seed)
        x = _particles(env)
        length = env.unwrapped.task_state()["length"]
        e = np.linalg.norm(x[-1] - x[0])
        ends.append(e)
        # Something to straighten, nothing crossed, all on the table within reach.
        assert e <= 0.6 * length + 1e-6
        assert np.abs(x[:, :2]).max() < 0.12
        assert np.allclose(x[:, 2], x[0, 2], atol=2e-4)
        env.reset(seed=seed)
        assert np.array_equal(_particles(env), x)
    assert np.std(ends) > 0.003
    if start == "u":
        # A U's ends are close together; an S's and a hook's farther apart.
        assert np.mean(ends) < 0.09


def test_the_loop_crosses_itself_and_the_upper_strand_is_over():
    env = gym.make(ENV, start="loop")
    for seed in range(5):
        env.reset(seed=seed)
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert info["crossings"] >= 1
        x = _particles(env)
        r = env.unwrapped.task_state()["radius"]
        assert x[:, 2].max() > 2.5 * r


def test_a_resting_cable_stays_put():
    env = gym.make(ENV, action_mode="delta")
    env.reset(seed=3)
    x0 = _particles(env)
    for _ in range(40):
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert not (term or trunc)
    # No memory of its shape, but it springs back toward straight only against friction:
    # it barely moves.
    assert np.abs(_particles(env) - x0).max() < 0.002
    assert abs(info["normalized_performance"]) < 0.02
    assert info["released"] and info["held"] == 0


def test_a_squeezing_pair_lifts_the_cable_and_opening_lets_go():
    env = gym.make(ENV, max_episode_steps=300)
    pol = CableScriptedPolicy(env)
    obs, _ = env.reset(seed=1002)
    lifted = False
    for _ in range(300):
        obs, _, term, trunc, info = env.step(pol(obs))
        if pol.PHASES[pol.phase] == "carry" and info["pinched"]:
            lifted |= _particles(env)[:, 2].max() > 0.008
        if pol.PHASES[pol.phase] == "rise" and pol.t > 5:
            assert info["held"] == 0
            break
    assert lifted


def test_goal_shape_level():
    env = gym.make(ENV, goal="shape")
    layout = dict((n, s) for n, s, _ in env.unwrapped.observation_layout)
    assert layout["goal_keypoints"] == layout["cable_keypoints"] == 30
    obs, _ = env.reset(seed=0)
    goal = np.asarray(env.unwrapped.task_state()["goal"])
    assert goal.shape == _particles(env).shape
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert info["goal_error"] > 0.005
    assert abs(info["normalized_performance"]) < 0.2
    with pytest.raises(ValueError, match="goal='straight'"):
        CableScriptedPolicy(env)


def test_bad_arguments_raise():
    with pytest.raises(dh.ArgumentError, match="`start`.*expected one of `loose`, `s`, `hook`, `u`, `loop`"):
        gym.make(ENV, start="knot")
    with pytest.raises(dh.ArgumentError, match="`goal`.*`straight`.*`shape`"):
        gym.make(ENV, goal="coil")
    with pytest.raises(dh.ConfigError, match="cable.n"):
        gym.make(ENV, task_config={"cable": {"n": 22}})
    with pytest.raises(dh.ConfigError, match="keypoints"):
        gym.make(ENV, task_config={"keypoints": 1})
    with pytest.raises(dh.ConfigError, match="needs at least 2 fingers"):
        gym.make(ENV, hand="one-finger")
