"""The best designs of a study as a benchmark suite (item 3 of issue 41: learning).

``write_suite`` picks the top K Pareto-optimal designs with at most ``max_actuators``
actuators (ranked by force-closure rate, then mean Q), and writes a suite YAML of the
benchmark's format whose action spaces are those designs' hand TOMLs beside paper-9 and
paper-5, on the task's row of the paper suite (its step budget and shipped PPO config).
``train_top`` runs it with the benchmark's ``run_suite``.
"""

from __future__ import annotations

import json
import os

import yaml

from ..errors import ConfigError


def top_designs(out: str, k: int, max_actuators: int | None = None) -> list[dict]:
    with open(os.path.join(out, "pareto.json")) as f:
        front = json.load(f)["front"]
    pool = [e for e in front if max_actuators is None or e["actuators"] <= max_actuators]
    pool.sort(
        key=lambda e: (
            -e["objectives"].get("force_closure_rate", 0.0),
            -e["objectives"].get("mean_q", 0.0),
            e["trial"],
        )
    )
    return pool[:k]


def _benchmark():
    # The one import of the trainer's harness (deltahands.training.benchmark once the
    # package is restructured): only training needs it, and it brings torch.
    from ..training import benchmark

    return benchmark


def write_suite(
    out: str, k: int, task: str, max_actuators: int | None = None, seeds=(0, 1), path: str | None = None
) -> str:
    paper = next((t for t in _benchmark().load_suite("paper")["tasks"] if t["task"] == task), None)
    if paper is None:
        raise ConfigError(f"--task: {task!r} is not a task of the paper suite")
    designs = top_designs(out, k, max_actuators)
    if not designs:
        raise ConfigError(f"--train-top: no Pareto-optimal design with at most {max_actuators} actuators in {out}")
    spaces = [
        {"name": d["name"], "hand": os.path.abspath(os.path.join(out, d["toml"])), "group": "design"} for d in designs
    ]
    spaces += [{"name": "paper-9", "hand": "paper-9"}, {"name": "paper-5", "hand": "paper-5"}]
    entry = {"task": task, "timesteps": paper["timesteps"], "set": paper.get("set", {}), "action_spaces": spaces}
    suite = {
        "name": f"design-top{k}-{task}",
        "description": f"the top {k} designs of {out} beside paper-9 and paper-5",
        "seeds": list(seeds),
        "tasks": [entry],
    }
    path = path or os.path.join(out, f"suite_top{k}_{task}.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(suite, f, sort_keys=False)
    return path


def train_top(
    out: str, k: int, task: str, max_actuators: int | None = None, seeds=(0, 1), results: str | None = None
) -> dict:
    path = write_suite(out, k, task, max_actuators, seeds)
    return _benchmark().run_suite(path, results or os.path.join(out, f"benchmark_top{k}_{task}"))
