"""The native SB3 VecEnv and SB3's own env checker."""

import itertools

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from deltahands.envs import ENV_IDS
from deltahands.sb3 import make_vec_env


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize(
    "hand, control",
    list(
        itertools.product(
            ["paper-12", "paper-9", "paper-5"],
            ["actuators", "fingertips", "synergy:circle", "synergy:circle_xy", "synergy:square"],
        )
    ),
)
def test_sb3_check_env(env_id, hand, control):
    env = gym.make(env_id, hand=hand, control=control)
    check_env(env.unwrapped, warn=False)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vec_env_terminal_observation_and_truncation(env_id):
    venv = make_vec_env(env_id, num_envs=4, seed=0, max_episode_steps=5)
    obs = venv.reset()
    assert obs.shape == (4, venv.observation_space.shape[0])
    saw_timeout = False
    m = venv.action_space.shape[0]
    for _ in range(12):
        hold = (obs[:, :m] / 0.02 * 2 - 1).astype(np.float32)  # keep the actuators still
        obs, rew, done, infos = venv.step(hold)
        assert rew.dtype == np.float32 and done.dtype == bool
        for d, info in zip(done, infos, strict=False):
            if d:
                assert info["terminal_observation"].shape == obs.shape[1:]
                saw_timeout |= info["TimeLimit.truncated"]
    assert saw_timeout


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vec_env_works_with_monitor_normalize_and_ppo(env_id):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = VecNormalize(VecMonitor(make_vec_env(env_id, num_envs=4, seed=1, max_episode_steps=10)))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    assert model.num_timesteps >= 128


def test_same_seed_same_vec_env_rollout():
    def run():
        venv = make_vec_env("DeltaHands/CubeReposition-v0", num_envs=2, seed=5)
        out = [venv.reset()]
        rng = np.random.default_rng(0)
        for _ in range(20):
            out.append(venv.step(rng.uniform(-1, 1, (2, venv.action_space.shape[0])).astype(np.float32))[0])
        return out

    for a, b in zip(run(), run(), strict=False):
        np.testing.assert_array_equal(a, b)
