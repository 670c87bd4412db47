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

from .errors import ArgumentError

DEFAULT_CONFIG = "cube_reposition.yaml"


def load_config(path: str | None = None, overrides: dict | None = None) -> dict:
    if path is None:
        text = resources.files("deltahands.configs").joinpath(DEFAULT_CONFIG).read_text()
    else:
        if not os.path.exists(path):
            raise ArgumentError(f"argument `config`: no such file {path!r}")
        with open(path) as f:
            text = f.read()
    cfg = yaml.safe_load(text)
    for key, value in (overrides or {}).items():
        node = cfg
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return cfg


def _make_env(cfg, seed, num_envs=None):
    from .sb3 import make_vec_env

    return make_vec_env(cfg["env_id"], num_envs=num_envs or cfg["num_envs"], seed=seed, **cfg.get("env", {}))


#: Metres of pose error per radian of yaw error: 0.1 rad counts as 5 mm, as the success
#: thresholds (5 mm, 0.1 rad) weigh them.
YAW_WEIGHT = 0.05


def evaluate(model, cfg, norm, episodes: int, seed: int, deterministic=True, policy=None, detail=False):
    """Success rate and mean final pose error over `episodes` episodes on held-out seeds:
    the goal position error plus `YAW_WEIGHT` times the yaw error (m). With `detail`, also the
    mean final position error (m) and yaw error (rad). `policy(obs) -> actions` replaces the
    model when given (baselines)."""
    n = min(episodes, cfg["num_envs"])
    venv = _make_env(cfg, seed, n)
    obs = venv.reset()
    done_eps, succ, dist, yaw = 0, [], [], []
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
                succ.append(infos[i]["is_success"])
                dist.append(infos[i]["goal_distance"])
                yaw.append(infos[i]["yaw_error"])
                done_eps += 1
                if done_eps >= episodes:
                    break
    venv.close()
    d, e = np.array(dist[:episodes]), np.array(yaw[:episodes])
    out = (float(np.mean(succ[:episodes])), float(np.mean(d + YAW_WEIGHT * e)))
    return out + (float(d.mean()), float(e.mean())) if detail else out


def _plot(curve, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["timesteps"] for r in curve]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, [r["success_rate"] for r in curve], "o-", color="tab:green", label="success rate")
    ax.set(xlabel="env steps", ylabel="success rate (deterministic policy)", ylim=(-0.02, 1.02), title=title)
    ax2 = ax.twinx()
    ax2.plot(steps, [1e3 * r["goal_distance"] for r in curve], "s--", color="tab:blue", label="final pose error")
    ax2.set_ylabel("final pose error (mm, 0.1 rad = 5 mm)")
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.9))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def train(cfg: dict, run_dir: str, progress_bar: bool = True, verbose: int = 0) -> dict:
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

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = 0

        def _on_step(self):
            if self.num_timesteps >= self.next:
                self.next += ev["every_timesteps"]
                s, d = evaluate(self.model, cfg, venv, ev["episodes_during"], ev["seed"])
                curve.append({"timesteps": int(self.num_timesteps), "success_rate": s, "goal_distance": d, "wall_time": time.time() - t0})
                self.logger.record("eval/success_rate", s)
                self.logger.record("eval/goal_distance", d)
            return True

    t0 = time.time()
    model.learn(int(cfg["total_timesteps"]), callback=Evaluate(), progress_bar=progress_bar)
    wall = time.time() - t0
    s, d, dpos, dyaw = evaluate(model, cfg, venv, ev["episodes_final"], ev["seed"], detail=True)
    curve.append({"timesteps": int(model.num_timesteps), "success_rate": s, "goal_distance": d, "wall_time": wall})
    model.save(os.path.join(run_dir, "model.zip"))
    venv.save(os.path.join(run_dir, "vecnormalize.pkl"))
    with open(os.path.join(run_dir, "eval.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(curve[0]))
        w.writeheader()
        w.writerows(curve)
    env = cfg.get("env", {})
    _plot(curve, os.path.join(run_dir, "learning_curve.png"), f"{cfg['env_id'].split('/')[-1]}, {env.get('hand')}, {env.get('control')}")
    summary = {
        "env_id": cfg["env_id"],
        "hand": env.get("hand"),
        "control": env.get("control"),
        "success_rate": s,
        "final_pose_error_m": d,
        "final_goal_distance_m": dpos,
        "final_yaw_error_rad": dyaw,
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
