"""Gymnasium environments of DeltaHands, registered on import of `deltahands` from the task
registry (`deltahands.tasks`)."""

from __future__ import annotations

import gymnasium as gym

from .state import get_state, set_state


def register_env(entry) -> None:
    """Register a task's Gymnasium id. The single env's time limit is Gymnasium's
    TimeLimit wrapper (the task's default for its default level, or make's
    max_episode_steps=); make_vec passes it to the vector env, which truncates in Rust."""
    if entry.id not in gym.registry:
        gym.register(
            id=entry.id,
            entry_point=f"{entry.module}:{entry.single}",
            vector_entry_point=f"{entry.module}:{entry.vector}",
            max_episode_steps=entry.time_limit(),
            disable_env_checker=False,
        )


def register_envs() -> None:
    """Register every task of the registry."""
    from .. import tasks

    tasks.entries()


def __getattr__(name):
    # ENV_IDS is read from the registry when asked for (the registry imports this package).
    if name == "ENV_IDS":
        from .. import tasks

        return [e.id for e in tasks.entries()]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
