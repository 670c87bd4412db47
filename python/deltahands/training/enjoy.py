"""``deltahands enjoy RUN_DIR``: replay a trained policy, render it, write a GIF or MP4."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def enjoy(
    run_dir: str,
    episodes: int = 3,
    gif: str | None = None,
    mp4: str | None = None,
    seed: int = 2_000_000,
    fps: int = 20,
    trust_pickles: bool = False,
):
    from .runs import load_actor

    cfg, policy = load_actor(run_dir, trust_pickles=trust_pickles)
    act = lambda o: policy(o[None])[0]  # noqa: E731
    env = gym.make(cfg["env_id"], render_mode="rgb_array", **cfg.get("env", {}))
    frames, wins = [], 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        frames.append(env.render())
        while True:
            obs, _, term, trunc, info = env.step(act(obs))
            frames.append(env.render())
            if term or trunc:
                wins += bool(info["is_success"])
                frames.extend([frames[-1]] * (fps // 2))
                break
    print(f"{wins} of {episodes} episodes succeeded")
    if gif:
        from PIL import Image

        imgs = [Image.fromarray(f).resize((320, 320)) for f in frames]
        imgs[0].save(gif, save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
        print(f"gif: {gif}")
    if mp4:
        import imageio.v2 as imageio

        imageio.mimwrite(mp4, np.stack(frames), fps=fps)
        print(f"mp4: {mp4}")
    return frames
