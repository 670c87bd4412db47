"""Clients on their own defaults (issue: every client on its defaults): Gymnasium 1.x's
next-step autoreset on the default `make_vec`, its vector wrappers, and probing clients
such as torchrl, which expect an unknown keyword argument to raise `TypeError`."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import deltahands as dh
from deltahands.envs import ENV_IDS


def _cleanrl_loop(envs, steps=40, seed=5):
    """CleanRL's PPO rollout, written for Gymnasium 1.x: next_obs is the next step's
    observation; an episode's end is read from the flags of the step that ends it."""
    rng = np.random.default_rng(0)
    next_obs, _ = envs.reset(seed=seed)
    out = []
    for _ in range(steps):
        action = rng.uniform(-1, 1, envs.action_space.shape).astype(np.float32)
        next_obs, reward, terminations, truncations, infos = envs.step(action)
        out.append((next_obs.copy(), np.asarray(reward, np.float64), terminations.copy(), truncations.copy()))
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_next_step_loop_on_the_default_make_vec_equals_gymnasium_s_sync_vector_env(env_id):
    kw = {"hand": "paper-9", "task_config": {"max_episode_steps": 12}}
    native = gym.make_vec(env_id, num_envs=3, **kw)
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    sync = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kw)
    a, b = _cleanrl_loop(native), _cleanrl_loop(sync)
    ends = 0
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
        ends += int((x[2] | x[3]).sum())
    assert ends >= 3, "the loop should cross episode ends"


def test_gymnasium_vector_wrappers_run_on_the_default_make_vec():
    from gymnasium.wrappers import vector as vw

    for wrap in (vw.NormalizeObservation, vw.NormalizeReward, vw.RecordEpisodeStatistics, vw.ClipAction):
        env = wrap(gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=2, task_config={"max_episode_steps": 4}))
        env.reset(seed=0)
        for _ in range(6):
            env.step(np.zeros(env.action_space.shape, np.float32))
        env.close()


def test_make_vec_with_wrappers_takes_the_sync_path():
    # Gymnasium refuses wrappers= with a vector entry point before calling it; the sync
    # vectorisation is the documented way.
    with pytest.raises(gym.error.Error, match="wrappers"):
        gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=2, wrappers=[gym.wrappers.RecordEpisodeStatistics])
    env = gym.make_vec(
        "DeltaHands/CubeReposition-v0",
        num_envs=2,
        vectorization_mode="sync",
        wrappers=[gym.wrappers.RecordEpisodeStatistics],
    )
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, np.float32))


def test_an_unknown_keyword_is_a_type_error_as_probing_clients_expect():
    # torchrl's GymEnv probes optional keyword arguments (frameskip, ...) and drops one
    # that raises TypeError; the error is still deltahands' ArgumentError naming it.
    for make in (
        lambda **k: gym.make("DeltaHands/CubeReposition-v0", **k),
        lambda **k: gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=1, **k),
    ):
        with pytest.raises(TypeError, match="frameskip") as e:
            make(frameskip=4)
        assert isinstance(e.value, dh.ArgumentError)


def _torchrl_probe(env_id, **kwargs):
    """What torchrl's GymEnv does with an optional keyword argument it is not sure the env
    takes: try it, and on TypeError make the env without it."""
    try:
        return gym.make(env_id, **kwargs)
    except TypeError:
        kwargs.pop("frameskip", None)
        return gym.make(env_id, **kwargs)


def test_the_torchrl_probe_makes_the_env():
    env = _torchrl_probe("DeltaHands/CubeReposition-v0", frameskip=1, hand="paper-5")
    assert env.unwrapped.hand.num_actuators == 5


def test_torchrl_gym_env_and_gym_wrapper_when_installed():
    torchrl_envs = pytest.importorskip(
        "torchrl.envs", reason="torchrl is not installed (the probe test above mimics it)"
    )
    env = torchrl_envs.GymEnv("DeltaHands/CubeReposition-v0")
    td = env.rollout(3)
    assert td["next", "reward"].shape[0] == 3
    wrapped = torchrl_envs.GymWrapper(gym.make("DeltaHands/CubeReposition-v0"))
    assert wrapped.rollout(2)["next", "reward"].shape[0] == 2
