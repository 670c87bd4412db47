"""Plot the learning curves of several runs of one task into one PNG.

    python training/plot_curves.py OUT.png RUN_DIR [RUN_DIR ...]

Each run directory holds the `eval.csv` and `summary.json` that `deltahands train` writes;
the legend names each run by its hand and control.
"""

import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from deltahands import tasks  # noqa: E402


def main(out, runs):
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for run in runs:
        with open(os.path.join(run, "eval.csv")) as f:
            rows = list(csv.DictReader(f))
        with open(os.path.join(run, "summary.json")) as f:
            s = json.load(f)
        key = next(k for k in rows[0] if k not in ("timesteps", "success_rate", "wall_time"))
        steps = [int(r["timesteps"]) / 1e6 for r in rows]
        label = f"{s['hand']}, {s['control']}"
        axes[0].plot(steps, [float(r["success_rate"]) for r in rows], "o-", label=label)
        curve = tasks.get(s["env_id"]).curve
        axes[1].plot(steps, [curve.scale * float(r[key]) for r in rows], "s-", label=label)
        task = s["env_id"].split("/")[-1]
    axes[0].set(
        xlabel="env steps (millions)", ylabel="success rate (deterministic policy)", ylim=(-0.02, 1.02), title=task
    )
    axes[1].set(xlabel="env steps (millions)", ylabel=curve.label, title=task)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
