"""What a task module declares: its :class:`TaskEntry` (names, env arguments, shipped
training config, metrics, plot settings), and its Gymnasium registration.

A task is one module ``deltahands/envs/<name>.py`` named after its Rust task (the Rust
registry, ``crates/deltahands-sim/src/tasks/registry.rs``, is the one list of tasks;
:mod:`deltahands.tasks` imports the module of each name it holds) that defines the env
classes and one ``TASK = TaskEntry(...)``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym

from .. import _native

#: Env arguments every task takes (besides ``hand``, ``task_config``, ``num_threads``,
#: ``render_mode``): top-level fields of the common config.
COMMON_ARGUMENTS = ("control", "action_mode", "privileged", "max_episode_steps")


@dataclass(frozen=True)
class Curve:
    """A task's learning-curve metric and how it is shown."""

    #: Its key in the task's metrics (the first key the metrics function returns).
    key: str
    #: Short name (report tables) and axis label (plots).
    name: str
    label: str
    #: Factor from the SI value to the unit shown, the unit, and the digits printed.
    scale: float = 1.0
    unit: str = ""
    digits: int = 2


@dataclass(frozen=True)
class TaskEntry:
    """What the rest of the package needs to know of a task."""

    #: Short name (``deltahands train --task NAME``, suites, results folders).
    name: str
    #: Gymnasium id.
    id: str
    #: Module with the env classes, and their names.
    module: str
    single: str
    vector: str
    #: The task's own env arguments (top-level fields of its config), in signature order.
    arguments: tuple[str, ...]
    #: The shipped PPO config (a file in ``deltahands/configs``).
    train_config: str
    #: Final infos of evaluation episodes -> the task's metrics; the first key is the
    #: learning curve's metric.
    metrics: Callable[[list[dict]], dict]
    curve: Curve
    #: Metrics -> the keys that ``summary.json`` adds.
    summary: Callable[[dict], dict]
    #: A summary -> one line the command line prints after training.
    describe: Callable[[dict], str]
    #: The benchmark's training-free measure: what counts as a useful contact state and its
    #: test ``(vector env, observations, info) -> bool per env``.
    useful_state: tuple[str, Callable] | None = None
    #: The native task this entry runs (its name in the Rust registry); the entry's name
    #: unless a Python entry reuses another task's physics.
    native: str = ""

    @property
    def label(self) -> str:
        """The id's name without version (``CubeReposition``): a row name in reports."""
        return self.id.split("/")[-1].rsplit("-v", 1)[0]

    @property
    def env_name(self) -> str:
        """The id's name (``CubeReposition-v0``)."""
        return self.id.split("/")[-1]

    @property
    def native_name(self) -> str:
        return self.native or self.name

    def default_config(self) -> dict:
        """The task's default config (flat, every field), from Rust."""
        return _native.default_config(self.native_name)

    def defaults(self) -> dict:
        """The env arguments and their defaults, from the Rust defaults."""
        cfg = self.default_config()
        out = {"hand": _default_hand(self.native_name)}
        out.update({k: cfg[k] for k in COMMON_ARGUMENTS + self.arguments})
        out["task_config"] = None
        return out

    def time_limit(self, **arguments) -> int:
        """The default time limit in env steps of the level the arguments set."""
        return _native.time_limit(self.native_name, arguments=arguments or None)

    def level_time_limit(self, env_kwargs: dict) -> int:
        """The default time limit of the level that env arguments choose (the task's own
        arguments among them; the others are ignored)."""
        return self.time_limit(**{k: env_kwargs[k] for k in self.arguments if k in env_kwargs})

    def classes(self):
        """The single and the vector env class."""
        m = importlib.import_module(self.module)
        return getattr(m, self.single), getattr(m, self.vector)


def _default_hand(native: str) -> str:
    return next(t["default_hand"] for t in _native.tasks() if t["name"] == native)


def register_env(entry: TaskEntry) -> None:
    """Register a task's Gymnasium id. The time limit is the env's own, in Rust (the level
    its arguments choose, or `max_episode_steps`): registered as None, so `gymnasium.make`
    adds no `TimeLimit` wrapper; the env reports its limit in `env.spec.max_episode_steps`."""
    if entry.id not in gym.registry:
        gym.register(
            id=entry.id,
            entry_point=f"{entry.module}:{entry.single}",
            vector_entry_point=f"{entry.module}:{entry.vector}",
            max_episode_steps=None,
            disable_env_checker=False,
        )
