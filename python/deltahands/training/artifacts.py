"""What every run directory of either backend holds in common: ``summary.json`` and the
learning curve's figure."""

from __future__ import annotations

import json
import os

from .. import tasks


def task_metrics(env_id: str):
    """The task of `env_id`: (its curve's axis label, scale, metrics function)."""
    e = tasks.get(env_id)
    return e.curve.label, e.curve.scale, e.metrics


def plot_curve(curve, path, title, env_id="DeltaHands/CubeReposition-v0"):
    """The learning curve's figure: success rate and the task's curve metric against env steps."""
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


def write_summary(
    run_dir: str, cfg: dict, success_rate: float, metrics: dict, timesteps: int, wall: float, **extra
) -> dict:
    """Write and return a run's ``summary.json`` (both backends): the env, the final
    evaluation's success rate and the task's summary of its metrics, the env steps, wall time
    and env steps/s, then the backend's own keys `extra`."""
    env = cfg.get("env", {}) or {}
    summary = {
        "env_id": cfg["env_id"],
        "hand": env.get("hand"),
        "control": env.get("control"),
        "success_rate": success_rate,
        **tasks.get(cfg["env_id"]).summary(metrics),
        "eval_episodes": cfg["eval"]["episodes_final"],
        "timesteps": timesteps,
        "wall_time_s": wall,
        "env_steps_per_s": timesteps / wall,
        **extra,
    }
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary
