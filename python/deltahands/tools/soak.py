"""Soak test: step every task for many env steps through autoresets and report resident
memory, physics errors and throughput as it goes.

    python -m deltahands.tools.soak --task all --steps 10000000 --out soak/
    python -m deltahands.tools.soak --out soak/ --table      # the Markdown table of what is done

Each task runs a native vector env of `--num-envs` envs. Actions alternate in blocks of
1,000 env steps between uniformly random ones and policy-like ones (a random walk with
steps of 0.1, clipped to the box, as a policy's smooth actions are). Every `--every` env
steps (default 1,000,000) a line goes to ``OUT/<task>.jsonl``: env steps so far, episodes
and physics errors in the block, resident memory (MB, from /proc), env steps/s of the
block. A run that is stopped resumes where its file ends (with fresh envs: a soak counts
steps, it does not replay them). Memory growth is reported after a warm-up block, since the
first million steps fill allocator pools and caches.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def rss_mb() -> float:
    """Resident memory of this process now, MB (Linux /proc; 0 where it is missing)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def _done(path: str) -> list[dict]:
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def soak_task(
    task: str,
    steps: int,
    out: str,
    num_envs: int = 64,
    num_threads: int | None = None,
    every: int = 1_000_000,
    seed: int = 0,
    log=print,
) -> list[dict]:
    """Soak one task (a name in `deltahands.tasks`) up to `steps` env steps in all, resuming
    from ``out/<task>.jsonl``; returns its lines."""
    import gymnasium as gym

    from .. import tasks

    entry = tasks.get(task)
    path = os.path.join(out, f"{entry.name}.jsonl")
    lines = _done(path)
    total = lines[-1]["env_steps"] if lines else 0
    segment = lines[-1]["segment"] + 1 if lines else 0  # one per process (a resumed run)
    if total >= steps:
        return lines
    env = gym.make_vec(
        entry.id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        num_threads=num_threads,
        autoreset_mode="same_step",
    )
    rng = np.random.default_rng(seed + len(lines))
    env.reset(seed=seed + 1000 * len(lines))
    shape = env.action_space.shape
    walk = np.zeros(shape, np.float32)
    block = dict(episodes=0, physics_errors=0)
    t0, n0 = time.perf_counter(), total
    os.makedirs(out, exist_ok=True)
    while total < steps:
        if (total // 1000) % 2 == 0:
            a = rng.uniform(-1, 1, shape).astype(np.float32)
        else:
            walk = np.clip(walk + rng.normal(0, 0.1, shape), -1, 1).astype(np.float32)
            a = walk
        _, _, term, trunc, info = env.step(a)
        ended = term | trunc
        if ended.any():
            block["episodes"] += int(ended.sum())
            block["physics_errors"] += int(np.asarray(info["final_info"]["physics_error"])[ended].sum())
        total += num_envs
        if total // every > (total - num_envs) // every or total >= steps:
            dt = time.perf_counter() - t0
            line = {
                "task": entry.name,
                "segment": segment,
                "env_steps": total,
                **block,
                "rss_mb": round(rss_mb(), 1),
                "env_steps_per_s": round((total - n0) / dt, 1),
                "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            }
            with open(path, "a") as f:
                f.write(json.dumps(line) + "\n")
            lines.append(line)
            log(
                f"{entry.name}: {total:,} env steps, {block['episodes']} episodes, {block['physics_errors']} "
                f"physics errors, {line['rss_mb']} MB, {line['env_steps_per_s']:,.0f} env steps/s"
            )
            block = dict(episodes=0, physics_errors=0)
            t0, n0 = time.perf_counter(), total
    env.close()
    return lines


def table(out: str) -> str:
    """The Markdown table of every task soaked into `out`: env steps, episodes, physics
    errors and their rate per million episodes, memory after the first block, its largest
    rise since and its change at the end within one process (the largest over processes),
    and throughput (first and last block)."""
    rows = [
        "| task | env steps | episodes | physics errors | per million episodes | memory after warm-up (MB) | "
        "largest rise since (MB) | change at the end (MB) | env steps/s, first / last block |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in sorted(f[:-6] for f in os.listdir(out) if f.endswith(".jsonl")):
        lines = _done(os.path.join(out, f"{name}.jsonl"))
        if not lines:
            continue
        eps = sum(line["episodes"] for line in lines)
        err = sum(line["physics_errors"] for line in lines)
        # Per process (a resumed soak is a new one): growth after its first block.
        segs: dict = {}
        for line in lines:
            segs.setdefault(line["segment"], []).append(line["rss_mb"])
        warm = lines[0]["rss_mb"]
        growth = max(max(r) - r[0] for r in segs.values())
        end = max(r[-1] - r[0] for r in segs.values())
        rate = 1e6 * err / eps if eps else float("nan")
        rows.append(
            f"| {name} | {lines[-1]['env_steps']:,} | {eps:,} | {err} | {rate:.1f} | {warm:.1f} | {growth:+.1f} "
            f"| {end:+.1f} | {lines[0]['env_steps_per_s']:,.0f} / {lines[-1]['env_steps_per_s']:,.0f} |"
        )
    return "\n".join(rows)


def main(argv=None) -> int:
    from .. import tasks

    p = argparse.ArgumentParser(prog="python -m deltahands.tools.soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--task", nargs="+", default=["all"], help=f"tasks to soak, or all ({' '.join(tasks.names())})")
    p.add_argument("--steps", type=int, default=10_000_000, help="env steps per task in all (default 10,000,000)")
    p.add_argument("--out", default="soak", help="results directory (default soak/); a rerun resumes from it")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--num-threads", type=int, default=None)
    p.add_argument("--every", type=int, default=1_000_000, help="env steps per reported block")
    p.add_argument("--table", action="store_true", help="print the Markdown table of OUT and exit")
    a = p.parse_args(argv)
    if a.table:
        print(table(a.out))
        return 0
    names = tasks.names() if a.task == ["all"] else a.task
    for t in names:
        tasks.get(t)  # an unknown name raises UnknownNameError listing the tasks
    if a.steps < 1 or a.every < 1 or a.num_envs < 1:
        p.error("--steps, --every and --num-envs must be >= 1")
    for t in names:
        soak_task(t, a.steps, a.out, a.num_envs, a.num_threads, a.every)
    print(table(a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
