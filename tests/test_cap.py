"""The cap task's own checks: the scripted gait opens the cap, doing nothing does not, the
circle synergy drives the gait, the levels and the free bottle work, bad levels raise."""

import gymnasium as gym
import numpy as np
import pytest

import deltahands as dh
from deltahands.policies import CapScriptedPolicy, evaluate_cap_scripted


def test_scripted_gait_opens_the_cap_in_at_least_7_of_10_seeds():
    r = evaluate_cap_scripted("paper-9", episodes=10, seed=1000)
    assert r["success"] >= 0.7, r


def test_circle_synergy_drives_the_gait():
    r = evaluate_cap_scripted("paper-9", episodes=5, seed=2000, control="synergy:circle")
    assert r["success"] >= 0.8, r


def test_doing_nothing_does_not_turn_the_cap():
    env = gym.make_vec(
        "DeltaHands/CapTwist-v0",
        num_envs=8,
        vectorization_mode="vector_entry_point",
        max_episode_steps=100,
        autoreset_mode="same_step",
    )
    obs, _ = env.reset(seed=3)
    m = env.unwrapped.hand.num_actuators
    hold = (obs[:, :m] / 0.02 * 2 - 1).astype(np.float32)
    for _ in range(100):
        obs, _, term, trunc, info = env.step(hold)
    turns = info["final_info"]["turns"]
    assert trunc.all() and not info["final_info"]["is_success"].any()
    assert np.abs(turns).max() < 0.002, turns


def test_paper5_cannot_twist_symmetrically():
    # Documented in the docstring: the scripted symmetric twist does not turn the cap.
    r = evaluate_cap_scripted("paper-5", episodes=3, seed=1000)
    assert r["success"] == 0.0 and abs(r["turns"]) < 0.05, r


@pytest.mark.parametrize("turns", [0.25, 1.0])
def test_levels_and_time_limits(turns):
    from deltahands.envs.cap import time_limit

    limit = time_limit(turns)
    env = gym.make("DeltaHands/CapTwist-v0", target_turns=turns, max_episode_steps=limit)
    pol = CapScriptedPolicy(env)
    obs, _ = env.reset(seed=7)
    assert obs[2 * 9] == pytest.approx(turns)  # target_turns follows the 9 + 9 actuator terms
    for n in range(limit):  # noqa: B007 (read after the loop)
        obs, _, term, trunc, info = env.step(pol(obs))
        if term or trunc:
            break
    assert info["is_success"] and info["turns"] >= turns
    assert n + 1 < limit


def test_free_bottle_and_remove_variants():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("DeltaHands/CapTwist-v0", free_bottle=True, remove=True)
    names = [n for n, _, _ in env.unwrapped.observation_layout]
    assert "bottle_pose" in names
    check_env(env.unwrapped, skip_render_check=True)
    from deltahands.envs.cap import time_limit

    assert (
        time_limit(remove=True)
        > time_limit(1.0)
        > time_limit(0.5)
        == gym.make("DeltaHands/CapTwist-v0").spec.max_episode_steps
    )


def test_bad_levels_raise_named_errors():
    with pytest.raises(dh.ConfigError, match="target_turns"):
        gym.make("DeltaHands/CapTwist-v0", target_turns=2.0)
    with pytest.raises(dh.ArgumentError, match="target_turns"):
        gym.make("DeltaHands/CapTwist-v0", target_turns=-1)
    with pytest.raises(dh.ArgumentError, match="target_turns"):
        gym.make("DeltaHands/CapTwist-v0", target_turns="half")
    with pytest.raises(dh.ArgumentError, match="max_episode_steps"):
        gym.make_vec("DeltaHands/CapTwist-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=0)


def test_scripted_gait_removes_the_cap_with_the_wrist():
    from deltahands.envs.cap import time_limit

    env = gym.make("DeltaHands/CapTwist-v0", remove=True, wrist=True, max_episode_steps=time_limit(remove=True))
    pol = CapScriptedPolicy(env)
    for seed in (1000, 1001):
        obs, _ = env.reset(seed=seed)
        pol.reset()
        while True:
            obs, _, term, trunc, info = env.step(pol(obs))
            if term or trunc:
                break
        assert info["is_success"] and info["cap_released"] and info["lift"] > 0.02, info
