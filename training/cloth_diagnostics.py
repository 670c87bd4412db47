"""What a trained cloth policy does, beyond success: `python training/cloth_diagnostics.py RUN...`.

For each run directory (a `deltahands train --task cloth` or benchmark run with its
`model.zip` and `vecnormalize.pkl`), 64 held-out episodes (seeds 1,000,000 and up, as the
training's evaluation) with the deterministic policy: the share of episodes in which a
fingertip pair ever pinched the cloth, and the best and final normalised performance.
Prints a Markdown table.
"""

import os
import sys

import numpy as np
import yaml


def diagnose(run_dir, episodes=64, seed=1_000_000):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from deltahands.sb3 import make_vec_env

    with open(os.path.join(run_dir, "config.yaml")) as f:
        cfg = yaml.safe_load(f)
    n = min(episodes, 64)
    venv = make_vec_env(cfg["env_id"], num_envs=n, seed=seed, **cfg.get("env", {}))
    norm = VecNormalize.load(os.path.join(run_dir, "vecnormalize.pkl"), venv)
    norm.training, norm.norm_reward = False, False
    model = PPO.load(os.path.join(run_dir, "model.zip"), device="cpu")
    obs = norm.reset()
    pinched = np.zeros(n, bool)
    best = np.full(n, -np.inf)
    done = np.zeros(n, bool)
    final_perf = np.zeros(n)
    while not done.all():
        act, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = norm.step(act)
        for i, info in enumerate(infos):
            if done[i]:
                continue
            pinched[i] |= bool(info["pinched"])
            best[i] = max(best[i], info["normalized_performance"])
            if dones[i]:
                done[i] = True
                final_perf[i] = info["normalized_performance"]
    venv.close()
    return cfg, pinched.mean(), best.mean(), final_perf.mean()


def main(argv):
    print("| run | hand, control | episodes with a pinch | best normalised performance (mean) | final (mean) |")
    print("|---|---|---|---|---|")
    for run in argv:
        cfg, p, b, f = diagnose(run)
        env = cfg.get("env", {})
        print(f"| {run} | {env.get('hand')}, {env.get('control')} | {100 * p:.0f}% | {b:.3f} | {f:.3f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
