"""``deltahands train``: SB3 PPO on a DeltaHands env from a YAML config.

It sets ``torch.set_num_threads(1)`` (beside the rayon pool on 2 cores), shows a progress
bar, logs to TensorBoard and CSV, evaluates the deterministic policy during training and on
100 held-out episodes at the end, and writes into the run directory: ``model.zip``,
``vecnormalize.pkl``, ``config.yaml``, ``progress.csv`` (SB3 log), ``eval.csv`` (the
learning curve), ``learning_curve.png`` and ``summary.json`` (success rate, final goal
distance, env steps/s, wall time).
"""

from __future__ import annotations

import copy
import csv
import json
import os
import time
from importlib import resources

import numpy as np
import yaml

from . import tasks
from .errors import ArgumentError

def load_config(path: str | None = None, overrides: dict | None = None, task: str = "cube") -> dict:
    """A config from `path`, or the shipped config of `task` (a name in
    `deltahands.tasks`), with dotted-key overrides (`set_dotted`)."""
    if path is None:
        text = resources.files("deltahands.configs").joinpath(tasks.get(task).train_config).read_text()
    else:
        if not os.path.exists(path):
            raise ArgumentError(f"argument `config`: no such file {path!r}")
        with open(path) as f:
            text = f.read()
    cfg = yaml.safe_load(text)
    for key, value in (overrides or {}).items():
        set_dotted(cfg, key, value)
    return cfg


def set_dotted(cfg: dict, key: str, value) -> None:
    """Set `cfg[a][b][c] = value` for `key` "a.b.c", making the mappings on the way."""
    node = cfg
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def _make_env(cfg, seed, num_envs=None):
    from .sb3 import make_vec_env

    return make_vec_env(cfg["env_id"], num_envs=num_envs or cfg["num_envs"], seed=seed, **cfg.get("env", {}))


def task_metrics(env_id: str):
    """The task of `env_id`: (its curve's axis label, scale, metrics function)."""
    e = tasks.get(env_id)
    return e.curve.label, e.curve.scale, e.metrics


def evaluate(model, cfg, norm, episodes: int, seed: int, deterministic=True, policy=None, detail=False):
    """Success rate and the task's curve metric over `episodes` episodes on held-out seeds
    (`deltahands.tasks`: for the cube the mean final pose error, position error plus 0.05 m
    per rad of yaw error; for the cap the mean final angle in turns; for the cloth the mean
    final normalised performance). With `detail`, also a dict of every metric of the task.
    `policy(obs) -> actions` replaces the model when given (baselines)."""
    n = min(episodes, cfg["num_envs"])
    venv = _make_env(cfg, seed, n)
    obs = venv.reset()
    done_eps, finals = 0, []
    started = np.ones(n, bool)
    while done_eps < episodes:
        if policy is not None:
            act = policy(obs)
        else:
            o = norm.normalize_obs(obs) if norm is not None else obs
            act, _ = model.predict(o, deterministic=deterministic)
        obs, _, dones, infos = venv.step(act)
        for i, d in enumerate(dones):
            if d and started[i]:
                finals.append(infos[i])
                done_eps += 1
                if done_eps >= episodes:
                    break
    venv.close()
    finals = finals[:episodes]
    metrics = task_metrics(cfg["env_id"])[2](finals)
    out = (float(np.mean([f["is_success"] for f in finals])), next(iter(metrics.values())))
    return out + (metrics,) if detail else out


def _plot(curve, path, title, env_id="DeltaHands/CubeReposition-v0"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["timesteps"] for r in curve]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, [r["success_rate"] for r in curve], "o-", color="tab:green", label="success rate")
    ax.set(xlabel="env steps", ylabel="success rate (deterministic policy)", ylim=(-0.02, 1.02), title=title)
    label, scale, fn = task_metrics(env_id)
    key = next(k for k in curve[0] if k not in ("timesteps", "success_rate", "wall_time"))
    ax2 = ax.twinx()
    ax2.plot(steps, [scale * r[key] for r in curve], "s--", color="tab:blue", label=label.split(" (")[0])
    ax2.set_ylabel(label)
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.9))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def train(cfg: dict, run_dir: str, progress_bar: bool = True, verbose: int = 0, callback=None) -> dict:
    """Train PPO as `cfg` says into `run_dir` and return the summary. `callback`: an extra
    SB3 callback (or list of them) run after the evaluation callback (the benchmark's
    suite-wide progress bar uses it); None changes nothing."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "config.yaml"), "w") as f:
        yaml.safe_dump(cfg, f)
    seed = int(cfg["seed"])
    nrm = cfg.get("normalize", {})
    venv = VecMonitor(_make_env(cfg, seed))
    venv = VecNormalize(venv, norm_obs=nrm.get("obs", True), norm_reward=nrm.get("reward", True), clip_obs=nrm.get("clip_obs", 10.0), gamma=cfg["ppo"].get("gamma", 0.99))
    ppo = copy.deepcopy(cfg["ppo"])
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=verbose, **ppo)
    model.set_logger(configure(run_dir, ["csv", "tensorboard"]))
    ev = cfg["eval"]
    curve = []
    key = tasks.get(cfg["env_id"]).curve.key

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = 0

        def _on_step(self):
            if self.num_timesteps >= self.next:
                self.next += ev["every_timesteps"]
                s, d = evaluate(self.model, cfg, venv, ev["episodes_during"], ev["seed"])
                curve.append({"timesteps": int(self.num_timesteps), "success_rate": s, key: d, "wall_time": time.time() - t0})
                self.logger.record("eval/success_rate", s)
                self.logger.record(f"eval/{key}", d)
            return True

    t0 = time.time()
    callbacks = Evaluate()
    if callback is not None:
        callbacks = [callbacks] + (list(callback) if isinstance(callback, (list, tuple)) else [callback])
    model.learn(int(cfg["total_timesteps"]), callback=callbacks, progress_bar=progress_bar)
    wall = time.time() - t0
    s, d, metrics = evaluate(model, cfg, venv, ev["episodes_final"], ev["seed"], detail=True)
    curve.append({"timesteps": int(model.num_timesteps), "success_rate": s, key: d, "wall_time": wall})
    model.save(os.path.join(run_dir, "model.zip"))
    venv.save(os.path.join(run_dir, "vecnormalize.pkl"))
    with open(os.path.join(run_dir, "eval.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(curve[0]))
        w.writeheader()
        w.writerows(curve)
    env = cfg.get("env", {})
    _plot(curve, os.path.join(run_dir, "learning_curve.png"), f"{cfg['env_id'].split('/')[-1]}, {env.get('hand')}, {env.get('control')}", cfg["env_id"])
    summary = {
        "env_id": cfg["env_id"],
        "hand": env.get("hand"),
        "control": env.get("control"),
        "success_rate": s,
        **tasks.get(cfg["env_id"]).summary(metrics),
        "eval_episodes": ev["episodes_final"],
        "timesteps": int(model.num_timesteps),
        "wall_time_s": wall,
        "env_steps_per_s": model.num_timesteps / wall,
    }
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    venv.close()
    return summary


def load_run(run_dir: str):
    """The trained model and the VecNormalize statistics (with a fresh one-env venv)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    with open(os.path.join(run_dir, "config.yaml")) as f:
        cfg = yaml.safe_load(f)
    model = PPO.load(os.path.join(run_dir, "model.zip"), device="cpu")
    norm = VecNormalize.load(os.path.join(run_dir, "vecnormalize.pkl"), _make_env(cfg, 0, 1))
    norm.training = False
    norm.norm_reward = False
    return cfg, model, norm
