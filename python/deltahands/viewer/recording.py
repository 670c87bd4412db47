"""Teleoperated episodes recorded as a Minari dataset, in the format of `deltahands
datasets record` (`deltahands.training.demos`): actions in the env's action space, each episode's
seed, observations, rewards, terminations, truncations and infos, and beside the dataset a
`deltahands.json` that `deltahands.training.demos.load` reads. Episodes are seeded `first_seed`,
`first_seed + 1`, ... in the order they were recorded, as the scripted demos are, so a
replay of an episode's actions from its seed regenerates it exactly."""

from __future__ import annotations

import os

import numpy as np

from . import _trainer


class Recorder:
    """Collects episodes step by step; `save` writes the finished ones."""

    def __init__(self, first_seed: int = _trainer.DEMO_SEED):
        self.first_seed = int(first_seed)
        self.episodes: list[dict] = []
        self.current: dict | None = None

    @property
    def next_seed(self) -> int:
        return self.first_seed + len(self.episodes)

    def begin(self, seed: int, obs) -> None:
        if seed != self.next_seed:
            raise ValueError(f"episode seeded {seed}, the recording's next seed is {self.next_seed}")
        self.current = {
            "seed": int(seed),
            "obs": [np.asarray(obs, np.float32)],
            "actions": [],
            "rewards": [],
            "terminations": [],
            "truncations": [],
            "infos": {},
        }

    def step(self, action, obs, reward, terminated, truncated, info) -> None:
        c = self.current
        if c is None:
            return
        c["obs"].append(np.asarray(obs, np.float32))
        c["actions"].append(np.asarray(action, np.float32))
        c["rewards"].append(float(reward))
        c["terminations"].append(bool(terminated))
        c["truncations"].append(bool(truncated))
        for k, v in info.items():
            if k.startswith("episode") or k in ("TimeLimit.truncated",):
                continue
            c["infos"].setdefault(k, []).append(v)

    def end(self, cut: bool = False) -> bool:
        """Close the current episode; `cut` when the operator stopped it before the env
        ended it (its last step is then marked truncated). An episode of no step is
        dropped. Returns whether one was kept."""
        c, self.current = self.current, None
        if c is None or not c["actions"]:
            return False
        if cut:
            c["truncations"][-1] = True
        self.episodes.append(c)
        return True

    def save(
        self, env, out: str, task: str, hand: str, control: str, env_kwargs: dict, dataset_id: str | None = None
    ) -> dict:
        """Write the finished episodes under the datasets root `out`; returns a summary
        with the dataset's `path`."""
        minari = _trainer._minari()
        from minari.data_collector import EpisodeBuffer

        if not self.episodes:
            raise ValueError("no finished episode to save: record at least one step")
        buffers = [
            EpisodeBuffer(
                id=i,
                seed=e["seed"],
                observations=np.asarray(e["obs"], np.float32),
                actions=np.asarray(e["actions"], np.float32),
                rewards=e["rewards"],
                terminations=e["terminations"],
                truncations=e["truncations"],
                infos={k: np.asarray(v) for k, v in e["infos"].items()},
            )
            for i, e in enumerate(self.episodes)
        ]
        name = dataset_id or _trainer.dataset_name(f"teleop-{task}", hand, control)
        wins = sum(bool(e["infos"].get("is_success", [False])[-1]) for e in self.episodes)
        summary = {
            "task": task,
            "hand": hand,
            "control": control,
            "env_kwargs": env_kwargs,
            "episodes": len(self.episodes),
            "noise": 0.0,
            "first_seed": self.first_seed,
            "success_rate": wins / len(self.episodes),
            "mean_return": float(np.mean([sum(e["rewards"]) for e in self.episodes])),
            "steps": int(sum(len(e["actions"]) for e in self.episodes)),
            "policy": "teleoperation (deltahands view)",
            "latent_fit_error_m": None,
        }
        # The format of `deltahands datasets record` (the trainer's writer, one copy).
        path = _trainer.write_dataset(
            minari, os.path.abspath(out), name, buffers, env, summary, algorithm="teleoperation (deltahands view)"
        )
        summary["path"] = path
        summary["dataset_id"] = name
        return summary
