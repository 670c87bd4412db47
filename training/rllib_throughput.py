"""Sampling and training throughput of PPO on one task with its shipped config: the SB3
backend against RLlib with the driver sampling (on all cores and on one), 1 and 2 env runners
on one Ray node, and 2
env runners on a two-node cluster started on this machine (docs/rllib.md has the table).

    python training/rllib_throughput.py [--task cube] [--iterations 3] [--rounds 3]

Needs the [rllib] extra and stable-baselines3. Every row trains the same config (the task's
num_envs split over the env runners, n_steps per env and iteration, its network and epochs):
- training env steps/s: env steps of `--iterations` whole PPO iterations (sampling,
  learning, weight sync) over their wall time, after one iteration of warm-up;
- sampling env steps/s: env steps over the wall time of sampling alone with the current
  policy (SB3: its rollout collection; RLlib: every env runner's `sample()` at once).
The rows take turns in `--rounds` rounds (the machine's speed drifts); each cell is the
median and the range of the rounds.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import ray
import torch

import deltahands.training.rllib as dr
from deltahands import tasks
from deltahands.training.train import load_config


class SB3:
    """The SB3 backend's PPO as `deltahands train` builds it (VecMonitor, VecNormalize)."""

    def __init__(self, cfg):
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

        from deltahands.sb3 import make_vec_env

        torch.set_num_threads(1)
        venv = VecNormalize(
            VecMonitor(make_vec_env(cfg["env_id"], num_envs=cfg["num_envs"], seed=0, **cfg["env"])),
            gamma=cfg["ppo"]["gamma"],
        )
        self.model = PPO("MlpPolicy", venv, device="cpu", seed=0, **cfg["ppo"])
        self.per_iteration = cfg["ppo"]["n_steps"] * cfg["num_envs"]
        self.sampling = []
        collect = self.model.collect_rollouts

        def timed(*a, **k):
            t = time.perf_counter()
            out = collect(*a, **k)
            self.sampling.append(time.perf_counter() - t)
            return out

        self.model.collect_rollouts = timed
        self.model.learn(self.per_iteration)  # warm-up

    def rates(self, iterations):
        self.sampling.clear()
        t = time.perf_counter()
        self.model.learn(self.per_iteration * iterations, reset_num_timesteps=False)
        steps = self.per_iteration * iterations
        return steps / (time.perf_counter() - t), steps / sum(self.sampling)


class RLlib:
    """RLlib's PPO from the same config with `runners` env runners."""

    def __init__(self, cfg, runners):
        self.algo = dr.ppo_config(cfg, runners).build_algo()
        self.runners = runners
        self.fragment = (
            cfg["ppo"]["n_steps"] * dr.rllib_settings(cfg, runners)["env_runners"]["num_envs_per_env_runner"]
        )
        self.nodes = len(
            set(
                self.algo.env_runner_group.foreach_env_runner(
                    lambda w: ray.get_runtime_context().get_node_id(), local_env_runner=runners == 0
                )
            )
        )
        # An iteration samples the train batch (and at most a step per env more) and learns
        # from it. (RLlib's own step counters would also count the sampling measured below.)
        self.batch = self.algo.config.train_batch_size_per_learner
        self.algo.train()  # warm-up

    def rates(self, iterations):
        t = time.perf_counter()
        for _ in range(iterations):
            self.algo.train()
        train_rate = self.batch * iterations / (time.perf_counter() - t)
        t, steps, fragment = time.perf_counter(), 0, self.fragment  # the lambda goes to the runners
        for _ in range(iterations):
            eps = self.algo.env_runner_group.foreach_env_runner(
                lambda w: w.sample(num_timesteps=fragment), local_env_runner=self.runners == 0
            )
            steps += sum(len(e) for batch in eps for e in batch)
        return train_rate, steps / (time.perf_counter() - t)


def measure(rows, rounds, iterations):
    """Each row's (training, sampling) rates: the median and range of `rounds` rounds, the
    rows taking turns in each round (the machine's speed drifts)."""
    got = {name: [] for name in rows}
    for _ in range(rounds):
        for name, row in rows.items():
            got[name].append(row.rates(iterations))
    return {name: np.array(v) for name, v in got.items()}


def line(label, runners, nodes, threads, r):
    cell = lambda x: f"{np.median(x):.0f} ({x.min():.0f} to {x.max():.0f})"  # noqa: E731
    return f"| {label} | {runners} | {nodes} | {threads} | {cell(r[:, 0])} | {cell(r[:, 1])} |"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python training/rllib_throughput.py")
    p.add_argument("--task", default="cube", choices=tasks.names())
    p.add_argument("--iterations", type=int, default=3, help="timed PPO iterations per row and round (default 3)")
    p.add_argument("--rounds", type=int, default=3, help="rounds in which the rows take turns (default 3)")
    args = p.parse_args(argv)
    cfg = load_config(task=args.task)
    cores = os.cpu_count() or 1
    print(
        f"machine: {platform.processor() or platform.machine()}, {cores} cores, load average "
        f"{os.getloadavg()[0]:.1f}; ray {ray.__version__}, torch {torch.__version__} on 1 thread"
    )
    print(
        f"task {cfg['env_id']}, shipped config: {cfg['num_envs']} envs, n_steps {cfg['ppo']['n_steps']} "
        f"({cfg['num_envs'] * cfg['ppo']['n_steps']} env steps per iteration), {cfg['ppo']['n_epochs']} epochs "
        f"of minibatches of {cfg['ppo']['batch_size']}, net {cfg['ppo']['policy_kwargs']['net_arch']}"
    )
    print(f"env steps/s, median (range) of {args.rounds} rounds of {args.iterations} iterations")
    print("| backend | env runners | nodes | rayon threads per sampler | training env steps/s | sampling env steps/s |")
    print("|---|---|---|---|---|---|")
    # The algorithms' 3 env runners live at once (idle but for their turns).
    ray.init(address="local", num_cpus=max(3, cores), include_dashboard=False)
    try:
        threads = load_config(task=args.task, overrides={"env.num_threads": cores})
        rows = {"sb3": SB3(cfg), "0t": RLlib(threads, 0), **{k: RLlib(cfg, k) for k in (0, 1, 2)}}
        got = measure(rows, args.rounds, args.iterations)
        print(line("SB3 (one process)", "-", 1, cores, got["sb3"]))
        print(line("RLlib", "0 (the driver samples)", 1, cores, got["0t"]))
        for k in (0, 1, 2):
            print(line("RLlib", "0 (the driver samples)" if k == 0 else k, rows[k].nodes, 1, got[k]), flush=True)
        for k in ("0t", 0, 1, 2):
            rows[k].algo.stop()
    finally:
        ray.shutdown()
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address)
    try:
        row = RLlib(cfg, 2)
        got = measure({"two": row}, args.rounds, args.iterations)
        print(line("RLlib, two-node cluster", 2, row.nodes, 1, got["two"]), flush=True)
        row.algo.stop()
    finally:
        ray.shutdown()
        cluster.shutdown()
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
