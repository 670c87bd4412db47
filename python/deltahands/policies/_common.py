"""What the scripted policies share: running a policy over seeded episodes."""

from __future__ import annotations


def _run_episodes(env_id: str, policy_cls, hand: str, episodes: int, seed: int, metric: str, **env_kwargs):
    """Run a scripted policy on seeded episodes: (successes, final `info[metric]` of each
    episode, steps of each successful one)."""
    import gymnasium as gym

    env = gym.make(env_id, hand=hand, **env_kwargs)
    pol = policy_cls(env)
    wins, finals, steps = 0, [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        pol.reset()
        n = 0
        while True:
            obs, _, term, trunc, info = env.step(pol(obs))
            n += 1
            if term or trunc:
                wins += bool(info["is_success"])
                finals.append(info[metric])
                if info["is_success"]:
                    steps.append(n)
                break
    return wins, finals, steps
