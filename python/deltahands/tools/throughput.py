"""Env throughput: ``python -m deltahands.tools.throughput [--task NAME|all] [--quick] [--json OUT]``.

For 1, 16, 64 and 256 envs on 1 thread and on all threads, the task's env steps/s with
uniform random actions (absolute targets: the worst case), policy-like actions (delta mode,
Gaussian with std exp(-1), what a fresh PPO policy of the shipped configs sends) and holding
the object (the cube held still in its reset grasp; the cap pinched by the closed fingers:
the situation of the ceiling's scene; the cloth pressed by the lowered fingertips), beside the
physics-only ceiling of the same schedule (worlds of that
held scene stepped with no task logic);
then PPO's steps/s with this env against the same PPO on a zero-cost env of equal spaces.

Against another commit, in one run (the machine's speed drifts, so a ratio is only good
between figures taken side by side):

    python -m deltahands.tools.throughput --baseline REV --rounds 3 --task all --json speed.json

builds REV once into ``target/bench-baseline/<commit>/`` (a git worktree and a venv that
sees this environment's packages), then alternates `bench_probe.py` runs of this build and of
the baseline's, ROUNDS each per task, and prints each figure's median on both sides and
their ratio (64 envs on all threads with random and policy-like actions, on one thread, the
2-thread scaling, the single env through `gymnasium.make`, the physics ceiling).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

from .. import _native, policies, tasks
from ..hands import DEFAULT_HAND, resolve_hand


def env_rate(
    num_envs: int,
    threads: int,
    seconds: float = 2.0,
    hand: str = DEFAULT_HAND,
    actions: str = "random",
    task: str = "cube",
) -> float:
    """Env steps/s with `actions="random"` (uniform in [-1, 1], absolute targets: the worst
    case, fingers jumping every step), `"policy"` (what a fresh PPO policy of the shipped
    configs sends: delta actions, Gaussian with std exp(-1)), or `"hold"` (the object held as
    in the physics-only ceiling's scene: the cube in its reset grasp, the cap pinched)."""
    mode = "delta" if actions == "policy" else "absolute"
    entry = tasks.get(task)
    env = gym.make_vec(
        entry.id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        hand=hand,
        num_threads=threads,
        action_mode=mode,
    )
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    hold = policies.hold(entry.name, env)
    if actions == "policy":
        acts = [np.clip(rng.normal(0, np.exp(-1), env.action_space.shape), -1, 1).astype(np.float32) for _ in range(16)]
    else:
        acts = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(16)]
    n, t0, k = 0, time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        obs, *_ = env.step(hold(obs) if actions == "hold" else acts[k % 16])
        n += num_envs
        k += 1
    return n / (time.perf_counter() - t0)


def ceiling(num_envs: int, threads: int, hand: str = DEFAULT_HAND, task: str = "cube") -> float:
    steps = max(20, int(4000 / num_envs))
    return _native.physics_ceiling(resolve_hand(hand), num_envs, threads, steps, task=task)


def ppo_rates(num_envs: int = 64, timesteps: int = 40_000, task: str = "cube"):
    """(env steps/s of PPO on the task's env, on a zero-cost env of equal spaces)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv

    from ..sb3 import make_vec_env

    torch.set_num_threads(1)
    real = make_vec_env(tasks.get(task).id, num_envs=num_envs, seed=0)

    class Free(VecEnv):
        def __init__(self, like):
            super().__init__(like.num_envs, like.observation_space, like.action_space)
            self._obs = np.zeros((like.num_envs,) + like.observation_space.shape, np.float32)

        def reset(self):
            return self._obs.copy()

        def step_async(self, actions):
            pass

        def step_wait(self):
            return (
                self._obs.copy(),
                np.zeros(self.num_envs, np.float32),
                np.zeros(self.num_envs, bool),
                [{} for _ in range(self.num_envs)],
            )

        def close(self):
            pass

        def get_attr(self, name, indices=None):
            return [None] * self.num_envs

        def set_attr(self, name, value, indices=None):
            pass

        def env_method(self, name, *a, indices=None, **k):
            return [None] * self.num_envs

        def env_is_wrapped(self, cls, indices=None):
            return [False] * self.num_envs

    from ..training.train import load_config

    ppo = load_config(task=task)["ppo"]  # the task's shipped PPO settings
    out = []
    for venv in (real, Free(real)):
        model = PPO("MlpPolicy", venv, device="cpu", seed=0, **ppo)
        t = time.perf_counter()
        model.learn(timesteps)
        out.append(model.num_timesteps / (time.perf_counter() - t))
    return tuple(out)


PROBE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_probe.py")
#: The probe's figures, in the order the comparison prints them.
#: The probe's figures: env steps/s, but `scaling` (a ratio) and the two single-env step
#: times in us (`python_overhead_us`, lower is better, and `single_native_us`).
FIGURES = (
    "random_64",
    "policy_64",
    "random_64_one_thread",
    "scaling",
    "single_gym_make",
    "python_overhead_us",
    "single_native_us",
    "ceiling_64",
)


def run_probe(python: str, task: str, seconds: float) -> dict:
    """One `bench_probe.py` run under `python` (an interpreter whose `deltahands` is the
    build to measure): its figures."""
    r = subprocess.run([python, PROBE, "--task", task, "--seconds", str(seconds)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"bench probe ({python}, {task}) failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def _git(*args, cwd=None) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()


def build_baseline(rev: str, root: str | None = None, log=print) -> str:
    """The interpreter of a venv with commit `rev` built into it, made once under
    ``target/bench-baseline/<commit>/`` of the repository at `root` (default: the one
    holding this file)."""
    root = root or _git("rev-parse", "--show-toplevel", cwd=os.path.dirname(os.path.abspath(__file__)))
    sha = _git("rev-parse", "--verify", f"{rev}^{{commit}}", cwd=root)
    base = os.path.join(root, "target", "bench-baseline", sha[:12])
    src, venv = os.path.join(base, "src"), os.path.join(base, "venv")
    python = os.path.join(venv, "bin", "python")
    done = os.path.join(base, "built")
    if os.path.exists(done):
        return python
    os.makedirs(base, exist_ok=True)
    if not os.path.isdir(src):
        _git("worktree", "add", "--detach", src, sha, cwd=root)
    log(f"building {sha[:12]} into {base} (about 2 minutes)")
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", venv], check=True)
    # --no-deps: the packages are this environment's; only deltahands differs.
    subprocess.run([python, "-m", "pip", "install", "-q", "--no-deps", src], check=True)
    open(done, "w").write(sha + "\n")
    return python


def compare(current: dict, baseline: dict) -> str:
    """Markdown table of each task's figures: median of this build's runs, of the
    baseline's, and their ratio. `current` and `baseline`: task -> list of probe results."""
    rows = ["| task | figure | this build | baseline | ratio |", "|---|---|---|---|---|"]
    for task in current:
        for f in FIGURES:
            a = [r[f] for r in current[task] if f in r]
            b = [r[f] for r in baseline.get(task, []) if f in r]
            if not a or not b:
                continue
            ma, mb = statistics.median(a), statistics.median(b)
            fmt = "{:.2f}" if f == "scaling" else "{:.1f}" if f.endswith("_us") else "{:,.0f}"
            rows.append(f"| {task} | {f} | {fmt.format(ma)} | {fmt.format(mb)} | {ma / mb:.2f}x |")
    return "\n".join(rows)


def against_baseline(rev: str, names, rounds: int, seconds: float, log=print) -> dict:
    """Alternate probe runs of this build and of `rev`'s, `rounds` each per task (the
    order flips every round, so a drift of the machine's speed hits both alike)."""
    base = build_baseline(rev, log=log)
    current: dict = {t: [] for t in names}
    baseline: dict = {t: [] for t in names}
    for r in range(rounds):
        for t in names:
            order = [(sys.executable, current), (base, baseline)]
            for python, into in order if r % 2 == 0 else order[::-1]:
                into[t].append(run_probe(python, t, seconds))
            if current[t][-1]["deltahands"] == baseline[t][-1]["deltahands"]:
                raise RuntimeError(
                    f"the baseline venv imports the same deltahands as this one ({base}: "
                    f"{current[t][-1]['deltahands']})"
                )
            log(
                f"round {r + 1}/{rounds}, {t}: random_64 {current[t][-1]['random_64']:,.0f} (this build) and "
                f"{baseline[t][-1]['random_64']:,.0f} (baseline)"
            )
    return {
        "baseline": rev,
        "baseline_commit": _git("rev-parse", rev),
        "rounds": rounds,
        "seconds": seconds,
        "current": current,
        "baseline_runs": baseline,
        "table": compare(current, baseline),
    }


def _meta() -> dict:
    try:
        commit = _git("rev-parse", "HEAD", cwd=os.path.dirname(os.path.abspath(__file__)))
    except (OSError, subprocess.CalledProcessError):
        commit = None
    return {
        "machine": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "commit": commit,
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m deltahands.tools.throughput")
    p.add_argument("--task", default="cube", choices=tasks.names() + ["all"], help="the task, or all (default cube)")
    p.add_argument("--quick", action="store_true", help="shorter runs (CI)")
    p.add_argument("--no-ppo", action="store_true", help="skip the PPO comparison")
    p.add_argument(
        "--json", metavar="OUT", help="also write the figures to OUT as JSON (to compare commits on one machine)"
    )
    p.add_argument(
        "--baseline",
        metavar="REV",
        help="compare with commit REV, built once into target/bench-baseline/, in alternating runs",
    )
    p.add_argument("--rounds", type=int, default=3, help="with --baseline: runs per side and task (default 3)")
    args = p.parse_args(argv)
    if args.rounds < 1:
        p.error("--rounds must be >= 1")
    names = tasks.names() if args.task == "all" else [args.task]
    secs = 0.5 if args.quick else 3.0
    if args.baseline:
        res = {**_meta(), **against_baseline(args.baseline, names, args.rounds, secs)}
        print(res["table"])
        if args.json:
            with open(args.json, "w") as f:
                json.dump(res, f, indent=1)
        return 0
    out = {**_meta(), "tasks": {}}
    for task in names:
        out["tasks"][task] = _table(task, secs, args.quick, args.no_ppo)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


def _table(task: str, secs: float, quick: bool, no_ppo: bool) -> dict:
    """Print the task's table (and the PPO comparison); return its figures."""
    cores = os.cpu_count() or 1
    rows = []
    print(
        f"machine: {platform.processor() or platform.machine()}, {cores} cores; {task} task, paper-9 hand, 20 Hz "
        "(5 x 10 ms physics steps)"
    )
    print(
        f"{'envs':>5} {'threads':>7} {'random actions':>15} {'policy-like':>12} {'holding the ' + task:>17} "
        f"{'physics ceiling':>16} {'share (hold)':>13}"
    )
    for n in (1, 16, 64, 256):
        for th in sorted({1, cores}):
            r = env_rate(n, th, secs, task=task)
            pl = env_rate(n, th, secs, actions="policy", task=task)
            h = env_rate(n, th, secs, actions="hold", task=task)
            c = ceiling(n, th, task=task)
            print(f"{n:>5} {th:>7} {r:>15.0f} {pl:>12.0f} {h:>17.0f} {c:>16.0f} {h / c:>13.0%}")
            rows.append({"envs": n, "threads": th, "random": r, "policy": pl, "hold": h, "ceiling": c})
    out: dict = {"rows": rows}
    # The deformable bodies of the task's scene, as the world describes them (none: no substeps).
    bodies = _native.substep_bodies(task, resolve_hand(DEFAULT_HAND))
    if bodies:
        cfg = tasks.default_config(task)
        sub = float(cfg[task]["substep"]) if isinstance(cfg.get(task), dict) and "substep" in cfg[task] else None
        per_step = round(cfg["control_dt"] / sub) if sub else None
        cost = _native.substep_cost(task, resolve_hand(DEFAULT_HAND), 16, 50 if quick else 200)
        when = (
            f" ({1e3 * sub:g} ms substeps, {per_step} per env step: {cost * per_step * 1e3:.2f} ms per env step)"
            if sub
            else ""
        )
        print(f"{task}: {cost * 1e6:.1f} us per substep of {' and '.join(bodies)} on one thread{when}")
        out[f"{task}_substep_s"] = cost
    if not no_ppo:
        ppo, free = ppo_rates(64, 8_192 if quick else 65_536, task=task)
        env_share = (1 / ppo - 1 / free) / (1 / ppo)
        print(
            f"PPO (shipped {task} config, 64 envs, torch 1 thread): {ppo:.0f} env steps/s with the {task} env, "
            f"{free:.0f} with a zero-cost env of equal spaces; the env's share of PPO wall time: {env_share:.0%}"
        )
        out["ppo"] = {"with_env": ppo, "zero_cost_env": free, "env_share": env_share}
    return out


if __name__ == "__main__":
    raise SystemExit(main())
