"""Gymnasium environments of DeltaHands, registered on import of `deltahands`."""

import gymnasium as gym

ENV_IDS = ["DeltaHands/CubeReposition-v0"]


def register_envs():
    if "DeltaHands/CubeReposition-v0" not in gym.registry:
        gym.register(
            id="DeltaHands/CubeReposition-v0",
            entry_point="deltahands.envs.cube:CubeRepositionEnv",
            vector_entry_point="deltahands.envs.cube:CubeRepositionVectorEnv",
            # The time limit is the task's own (max_episode_steps=), reported as truncation.
            disable_env_checker=False,
        )
