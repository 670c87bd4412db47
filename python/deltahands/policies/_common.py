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


def deformable_summary(wins: int, episodes: int, perf: list, steps: list) -> dict:
    """What the cloth's and the cable's scripted evaluations report: success rate, mean final
    normalised performance, mean and largest steps of a success."""
    import numpy as np

    return {
        "success": wins / episodes,
        "normalized_performance": float(np.mean(perf)),
        "steps": float(np.mean(steps)) if steps else float("nan"),
        "max_steps": int(max(steps)) if steps else 0,
    }


def press_down(env):
    """Holding actions of a task with a translating wrist (the cloth's and the cable's
    ceiling scene): the actuators held where they are, the wrist lowered."""
    import numpy as np

    m = env.unwrapped.hand.num_actuators
    stroke = env.unwrapped.hand.actuator_stroke
    down = lambda o: np.tile([0.0, 0.0, -1.0], (o.shape[0], 1))  # noqa: E731
    return lambda o: np.concatenate([2 * o[:, :m] / stroke - 1, down(o)], 1).astype(np.float32)
