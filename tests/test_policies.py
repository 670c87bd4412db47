"""Baselines of the cube task: do-nothing rarely succeeds; the scripted policy reaches goals."""

import gymnasium as gym
import numpy as np
import pytest

from deltahands.policies import CubeScriptedPolicy, evaluate_cube_scripted


def test_do_nothing_succeeds_in_at_most_5_percent():
    env = gym.make_vec(
        "DeltaHands/CubeReposition-v0", num_envs=25, vectorization_mode="vector_entry_point", autoreset_mode="same_step"
    )
    obs, _ = env.reset(seed=100)
    m = env.unwrapped.hand.num_actuators
    hold = (obs[:, :m] / 0.02 * 2 - 1).astype(np.float32)  # keep the reset grasp
    episodes = successes = 0
    while episodes < 100:
        obs, _, term, trunc, info = env.step(hold)
        done = term | trunc
        if done.any():
            successes += int(info["final_info"]["is_success"][done].sum())
            episodes += int(done.sum())
            hold[done] = (obs[done, :m] / 0.02 * 2 - 1).astype(np.float32)
    assert successes / episodes <= 0.05, f"{successes} of {episodes}"


@pytest.mark.parametrize("hand, minimum", [("paper-12", 0.8), ("paper-9", 0.8)])
def test_scripted_policy_reaches_goals(hand, minimum):
    assert evaluate_cube_scripted(hand, episodes=20) >= minimum


def test_scripted_policy_needs_privileged_observations():
    env = gym.make("DeltaHands/CubeReposition-v0", privileged=False)
    with pytest.raises(ValueError, match="privileged"):
        CubeScriptedPolicy(env)
