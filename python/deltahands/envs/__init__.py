"""Gymnasium environments of DeltaHands, registered on import of `deltahands`."""

import gymnasium as gym

from .. import _native

ENV_IDS = ["DeltaHands/CubeReposition-v0", "DeltaHands/CapTwist-v0", "DeltaHands/ClothFold-v0"]
# id: (module, single env, vector env, default time limit in env steps). The single env's
# time limit is Gymnasium's TimeLimit wrapper (this default or make's max_episode_steps=);
# make_vec passes it to the vector env, which truncates in Rust.
_CLASSES = {
    "DeltaHands/CubeReposition-v0": ("cube", "CubeRepositionEnv", "CubeRepositionVectorEnv", 100),
    "DeltaHands/CapTwist-v0": ("cap", "CapTwistEnv", "CapTwistVectorEnv", _native.cap_time_limit(0.5, False)),
    "DeltaHands/ClothFold-v0": ("cloth", "ClothFoldEnv", "ClothFoldVectorEnv", _native.cloth_time_limit(1)),
}


def register_envs():
    for env_id, (module, single, vector, limit) in _CLASSES.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=f"deltahands.envs.{module}:{single}",
                vector_entry_point=f"deltahands.envs.{module}:{vector}",
                max_episode_steps=limit,
                disable_env_checker=False,
            )
