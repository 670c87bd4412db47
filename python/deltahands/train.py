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

from . import tasks, train_config
from .errors import ArgumentError, ConfigError

def load_config(path: str | None = None, overrides: dict | None = None, task: str = "cube") -> dict:
    """A config from `path`, or the shipped config of `task` (a name in
    `deltahands.tasks`), with dotted-key overrides (`set_dotted`)."""
    if path is None:
        text = resources.files("deltahands.configs").joinpath(tasks.get(task).train_config).read_text()
    else:
        if not os.path.exists(path):
            raise ArgumentError(f"argument `config`: no such file {path!r}")
        with open(path) as f:
            text = f.read()
    where = path or f"the shipped {task} config"
    if overrides:
        where += f" with overrides {', '.join(overrides)}"
    cfg = train_config.parse_yaml(text, where)
    if not isinstance(cfg, dict):
        train_config.check(cfg, where)
    for key, value in (overrides or {}).items():
        set_dotted(cfg, key, value)
    return train_config.check(cfg, where)


def set_dotted(cfg: dict, key: str, value) -> None:
    """Set `cfg[a][b][c] = value` for `key` "a.b.c", making the mappings on the way."""
    node = cfg
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(f"override {key!r}: expected dotted keys like ppo.n_steps")
    for i, p in enumerate(parts[:-1]):
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"override {key!r}: {'.'.join(parts[: i + 1])} is {node!r}, not a mapping")
    node[parts[-1]] = value


def with_level_time_limit(cfg: dict) -> dict:
    """`cfg` with `env.max_episode_steps` set to the time limit of the level its env
    arguments choose, when that differs from the id's registered one and the config sets
    none: `gymnasium.make` applies the registered limit, which is the default level's (a
    two-fold cloth would be cut at one fold's 125 steps instead of its own 249)."""
    env = dict(cfg.get("env") or {})
    if env.get("max_episode_steps") is not None or "task_config" in env:
        return cfg
    entry = tasks.get(cfg["env_id"])
    limit = entry.level_time_limit(env)
    if limit == entry.time_limit():
        return cfg
    return {**cfg, "env": {**env, "max_episode_steps": int(limit)}}


def _make_env(cfg, seed, num_envs=None):
    from .sb3 import make_vec_env

    return make_vec_env(cfg["env_id"], num_envs=num_envs or cfg["num_envs"], seed=seed, **cfg.get("env", {}))


def task_metrics(env_id: str):
    """The task of `env_id`: (its curve's axis label, scale, metrics function)."""
    e = tasks.get(env_id)
    return e.curve.label, e.curve.scale, e.metrics


def evaluate(model, cfg, norm, episodes: int, seed: int, deterministic=True, policy=None, detail=False):
    """Success rate and the task's curve metric over `episodes` episodes on held-out seeds
    (`deltahands.tasks`: for the cube the mean final pose error, position error plus 0.05 m
    per rad of yaw error; for the cap the mean final angle in turns; for the cloth the mean
    final normalised performance). With `detail`, also a dict of every metric of the task.
    `policy(obs) -> actions` replaces the model when given (baselines)."""
    n = min(episodes, cfg["num_envs"])
    venv = _make_env(cfg, seed, n)
    obs = venv.reset()
    done_eps, finals = 0, []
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
                finals.append(infos[i])
                done_eps += 1
                if done_eps >= episodes:
                    break
    venv.close()
    finals = finals[:episodes]
    metrics = task_metrics(cfg["env_id"])[2](finals)
    out = (float(np.mean([f["is_success"] for f in finals])), next(iter(metrics.values())))
    return out + (metrics,) if detail else out


def _plot(curve, path, title, env_id="DeltaHands/CubeReposition-v0"):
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


class Interrupted(Exception):
    """Training stopped on SIGINT or SIGTERM after saving a checkpoint."""


def _demos(cfg: dict, a: dict, run_dir: str, progress: bool):
    """The run's demonstrations: the configured dataset, the one recorded in an earlier
    attempt of this run, or a new recording in the run's action space."""
    from . import demos

    d = a["demos"]
    if d["dataset"]:
        return demos.load(d["dataset"])
    env = {k: v for k, v in cfg.get("env", {}).items() if k != "num_threads"}
    entry = tasks.get(cfg["env_id"])
    name = demos.dataset_name(entry.name, env.get("hand", "paper-9"), env.get("control", "actuators"))
    path = os.path.join(run_dir, "demos", *name.split("/"))
    if not os.path.isfile(os.path.join(path, "deltahands.json")):
        kw = {k: v for k, v in env.items() if k not in ("hand", "control")}
        demos.record(entry.name, env.get("hand", "paper-9"), env.get("control", "actuators"), episodes=int(d["episodes"]), out=os.path.join(run_dir, "demos"), seed=int(d["seed"]), env_kwargs=kw, noise=float(d["noise"]), progress=progress)
    return demos.load(path)


def train(cfg: dict, run_dir: str, progress_bar: bool = True, verbose: int = 0, callback=None, resume: bool = False, log=None) -> dict:
    """Train PPO as `cfg` says into `run_dir` and return the summary. `callback`: an extra
    SB3 callback (or list of them) run after the evaluation callback (the benchmark's
    suite-wide progress bar uses it); None changes nothing.

    Training aids (`cfg["aids"]`, see `deltahands.aids`) are off unless the config turns
    them on. Every `checkpoint.every_timesteps` env steps, and on SIGINT or SIGTERM, the run
    saves a checkpoint (`run_dir/checkpoint/`: model and optimiser, normalisation, step
    count, random generators, the training envs' states and the learning curve so far,
    all as of the last PPO update) and, on a signal, raises `Interrupted`. With `resume`
    it continues from the checkpoint: the evaluations and the final step count are those of
    an uninterrupted run."""
    import pickle
    import signal

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from . import aids

    say = log or (lambda m: None)
    train_config.check(cfg)
    if not resume:
        cfg = with_level_time_limit(cfg)
    torch.set_num_threads(1)
    os.makedirs(run_dir, exist_ok=True)
    ckpt_dir = os.path.join(run_dir, "checkpoint")
    if resume:
        if not os.path.isfile(os.path.join(ckpt_dir, "state.pkl")):
            raise ArgumentError(f"argument `resume`: {run_dir!r} has no checkpoint to resume (checkpoint/state.pkl)")
    else:
        with open(os.path.join(run_dir, "config.yaml"), "w") as f:
            yaml.safe_dump(cfg, f)
    a = aids.settings(cfg)
    seed = int(cfg["seed"])
    gamma = cfg["ppo"].get("gamma", 0.99)
    nrm = cfg.get("normalize", {})
    native = _make_env(cfg, seed)
    demo = None
    if aids.any_enabled(a):
        demo = _demos(cfg, a, run_dir, progress_bar)
        say(f"demonstrations: {len(demo.lengths)} episodes, {len(demo.observations)} steps, scripted success {100 * demo.summary['success_rate']:.0f}% (noise {demo.summary.get('noise', 0.0)})")
    inner = native
    starts = None
    if a["curriculum"]["enabled"]:
        from .demos import replay_states

        c = a["curriculum"]
        states = replay_states(demo, points=c["points"], episodes=int(c["episodes"]), env_kwargs={"max_episode_steps": None})
        starts = aids.demo_starts(native, states, float(c["fraction"]), float(c["anneal_timesteps"]), seed=seed)
        inner = starts
        say(f"curriculum: {len(states)} start states, fraction {c['fraction']} annealed over {c['anneal_timesteps']:g} env steps")
    venv = VecNormalize(VecMonitor(inner), norm_obs=nrm.get("obs", True), norm_reward=nrm.get("reward", True), clip_obs=nrm.get("clip_obs", 10.0), gamma=gamma)
    ev = cfg["eval"]
    curve: list[dict] = []
    key = tasks.get(cfg["env_id"]).curve.key
    aid_report: dict = {}
    wall0 = 0.0
    ck = None
    if resume:
        with open(os.path.join(ckpt_dir, "state.pkl"), "rb") as f:
            ck = pickle.load(f)
        model = PPO.load(os.path.join(ckpt_dir, "model.zip"), env=venv, device="cpu")
        model.num_timesteps = ck["num_timesteps"]
        for i, st in enumerate(ck["env_states"]):
            native.set_state(i, st)
        venv.obs_rms, venv.ret_rms, venv.returns = ck["obs_rms"], ck["ret_rms"], ck["returns"]
        model._last_obs, model._last_episode_starts = ck["last_obs"], ck["last_episode_starts"]
        venv.old_obs = ck["old_obs"]
        torch.set_rng_state(ck["torch_rng"])
        np.random.set_state(ck["numpy_rng"])
        if starts is not None:
            starts.rng.bit_generator.state, starts.t, starts.started = ck["starts"]
        curve, aid_report, wall0 = ck["curve"], ck["aids"], ck["wall_time"]
        say(f"resuming {run_dir} at {model.num_timesteps} env steps")
    else:
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=verbose, **copy.deepcopy(cfg["ppo"]))
        if demo is not None:
            aids.seed_normalization(venv, demo, gamma)
        if a["bc"]["enabled"]:
            b = a["bc"]
            t_bc = time.time()
            aid_report["bc"] = aids.behaviour_clone(model, venv, demo, int(b["epochs"]), int(b["batch_size"]), float(b["learning_rate"]), bool(b["value"]), gamma, log_std=b["log_std"], seed=seed)
            aid_report["bc"]["wall_time_s"] = time.time() - t_bc
            say(f"behaviour cloning: {b['epochs']} epochs on {aid_report['bc']['samples']} steps, nll {aid_report['bc']['nll_first']:.2f} -> {aid_report['bc']['nll_last']:.2f}")
    model.set_logger(configure(run_dir, ["csv", "tensorboard"]))
    every_ckpt = int((cfg.get("checkpoint") or {}).get("every_timesteps", 200_000))

    class Evaluate(BaseCallback):
        def __init__(self, next_at):
            super().__init__()
            self.next = next_at

        def _on_step(self):
            if self.num_timesteps >= self.next:
                self.next += ev["every_timesteps"]
                s, d = evaluate(self.model, cfg, venv, ev["episodes_during"], ev["seed"])
                curve.append({"timesteps": int(self.num_timesteps), "success_rate": s, key: d, "wall_time": wall0 + time.time() - t0})
                self.logger.record("eval/success_rate", s)
                self.logger.record(f"eval/{key}", d)
            return True

    stop = {"signal": None}

    class Checkpoint(BaseCallback):
        """Keeps the state as of the last PPO update (the start of each rollout) and saves
        it every `every_ckpt` env steps and when a signal stops the run."""

        def __init__(self, next_at):
            super().__init__()
            self.next = next_at
            self.snap = None

        def _on_rollout_start(self):
            self.snap = {
                "num_timesteps": int(self.model.num_timesteps),
                "env_states": [native.get_state(i) for i in range(native.num_envs)],
                "obs_rms": copy.deepcopy(venv.obs_rms),
                "ret_rms": copy.deepcopy(venv.ret_rms),
                "returns": venv.returns.copy(),
                "old_obs": venv.old_obs.copy(),
                "last_obs": self.model._last_obs.copy(),
                "last_episode_starts": self.model._last_episode_starts.copy(),
                "torch_rng": torch.get_rng_state(),
                "numpy_rng": np.random.get_state(),
                "starts": (copy.deepcopy(starts.rng.bit_generator.state), starts.t, starts.started) if starts is not None else None,
                "curve": copy.deepcopy(curve),
                "eval_next": evaluator.next,
                "ckpt_next": self.next,
                "aids": copy.deepcopy(aid_report),
                "wall_time": wall0 + time.time() - t0,
            }
            if self.model.num_timesteps >= self.next and self.model.num_timesteps > 0:
                self.next += every_ckpt
                self.snap["ckpt_next"] = self.next
                self.save()

        def save(self):
            os.makedirs(ckpt_dir, exist_ok=True)
            self.model.save(os.path.join(ckpt_dir, "model.zip"))
            with open(os.path.join(ckpt_dir, "state.tmp"), "wb") as f:
                pickle.dump(self.snap, f)
            os.replace(os.path.join(ckpt_dir, "state.tmp"), os.path.join(ckpt_dir, "state.pkl"))

        def _on_step(self):
            return stop["signal"] is None

    evaluator = Evaluate(ck["eval_next"] if ck else 0)
    saver = Checkpoint(ck["ckpt_next"] if ck else every_ckpt)
    callbacks = [evaluator]
    if a["bc_during"]["enabled"]:
        b = a["bc_during"]
        callbacks.append(aids.bc_during_callback(demo, venv, float(b["coef"]), int(b["steps"]), int(b["batch_size"]), float(b["anneal_timesteps"]), float(cfg["ppo"].get("learning_rate", 3e-4)), seed=seed))
    if callback is not None:
        callbacks += list(callback) if isinstance(callback, (list, tuple)) else [callback]
    callbacks.append(saver)

    def on_signal(signum, frame):
        stop["signal"] = signum

    old = {}
    import threading

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, on_signal)
    t0 = time.time()
    try:
        remaining = int(cfg["total_timesteps"]) - (model.num_timesteps if resume else 0)
        model.learn(max(0, remaining), callback=callbacks, progress_bar=progress_bar, reset_num_timesteps=not resume)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    if stop["signal"] is not None:
        saver.save()
        venv.close()
        raise Interrupted(f"stopped by signal {stop['signal']} at {saver.snap['num_timesteps']} env steps; checkpoint in {ckpt_dir}; continue with `deltahands train --resume {run_dir}`")
    wall = wall0 + time.time() - t0
    s, d, metrics = evaluate(model, cfg, venv, ev["episodes_final"], ev["seed"], detail=True)
    curve.append({"timesteps": int(model.num_timesteps), "success_rate": s, key: d, "wall_time": wall})
    model.save(os.path.join(run_dir, "model.zip"))
    venv.save(os.path.join(run_dir, "vecnormalize.pkl"))
    with open(os.path.join(run_dir, "eval.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(curve[0]))
        w.writeheader()
        w.writerows(curve)
    env = cfg.get("env", {})
    _plot(curve, os.path.join(run_dir, "learning_curve.png"), f"{cfg['env_id'].split('/')[-1]}, {env.get('hand')}, {env.get('control')}", cfg["env_id"])
    if starts is not None:
        aid_report["curriculum"] = {"start_states": len(states), "episodes_started_from_demos": int(starts.started)}
    if demo is not None:
        aid_report["demos"] = {k: demo.summary[k] for k in ("episodes", "success_rate", "noise", "latent_fit_error_m") if k in demo.summary}
    aids_on = {k: bool(a[k]["enabled"]) for k in ("bc", "bc_during", "curriculum")}
    summary = write_summary(run_dir, cfg, s, metrics, int(model.num_timesteps), wall, aids=aids_on, aid_report=aid_report)
    venv.close()
    return summary


def write_summary(run_dir: str, cfg: dict, success_rate: float, metrics: dict, timesteps: int, wall: float, **extra) -> dict:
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


def load_actor(run_dir: str, deterministic: bool = True):
    """The config and the policy ``act(obs (n, d)) -> actions (n, k)`` of a finished run of
    either backend: SB3's model and normalisation statistics, or, when ``summary.json`` says
    ``backend: rllib``, the RLlib checkpoint (`deltahands.rllib.load_policy`)."""
    summary = os.path.join(run_dir, "summary.json")
    if os.path.isfile(summary):
        with open(summary) as f:
            backend = json.load(f).get("backend", "sb3")
        if backend == "rllib":
            from .rllib import load_policy

            cfg, policy = load_policy(run_dir)
            return cfg, lambda obs: policy(obs, deterministic=deterministic)
    if not os.path.isfile(os.path.join(run_dir, "model.zip")):
        raise ArgumentError(f"argument `run_dir`: {run_dir!r} holds no trained model (model.zip; an unfinished run has only checkpoint/)")
    cfg, model, norm = load_run(run_dir)
    return cfg, lambda obs: model.predict(norm.normalize_obs(obs), deterministic=deterministic)[0]


def evaluate_run(run_dir: str, episodes: int = 100, seed: int = 1_000_000, deterministic: bool = True) -> dict:
    """Run a trained run's policy (its model, normalisation statistics and config) for
    `episodes` episodes seeded `seed`, `seed + 1`, ... (one episode per seed, in batches of
    at most the config's `num_envs` envs) and return the success rate, the mean return
    (the env's own reward), the task's metrics and, per boolean info key, the fraction of
    episodes in which it was true at some step (for the cloth, `pinched` is the pinch
    rate)."""
    from .sb3 import make_vec_env

    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ArgumentError(f"argument `episodes`: expected an integer >= 1, got {episodes!r}")
    cfg, act = load_actor(run_dir, deterministic)
    entry = tasks.get(cfg["env_id"])
    n_max = int(cfg.get("num_envs", 64))
    finals, returns, ever = [], [], {}
    done_total = 0
    while done_total < episodes:
        n = min(n_max, episodes - done_total)
        venv = make_vec_env(cfg["env_id"], num_envs=n, seed=int(seed) + done_total, **cfg.get("env", {}))
        obs = venv.reset()
        ret = np.zeros(n)
        flags = None
        alive = np.ones(n, bool)
        while alive.any():
            obs, rew, dones, infos = venv.step(act(obs))
            ret += np.where(alive, rew, 0.0)
            for i in np.flatnonzero(alive):
                info = infos[i]
                if flags is None:
                    flags = [k for k in venv.venv.info_keys if isinstance(info.get(k), bool) and k not in ("is_success", "physics_error")]
                    ever_ep = np.zeros((n, len(flags)), bool)
                for j, k in enumerate(flags):
                    ever_ep[i, j] |= bool(info.get(k, False))
                if dones[i]:
                    finals.append({k: v for k, v in info.items() if k != "terminal_observation"})
                    returns.append(float(ret[i]))
                    for j, k in enumerate(flags):
                        ever.setdefault(k, []).append(bool(ever_ep[i, j]))
                    alive[i] = False
        venv.close()
        done_total += n
    metrics = entry.metrics(finals)
    return {
        "run_dir": os.path.abspath(run_dir),
        "env_id": cfg["env_id"],
        "hand": cfg.get("env", {}).get("hand"),
        "control": cfg.get("env", {}).get("control"),
        "episodes": len(finals),
        "seed": int(seed),
        "deterministic": bool(deterministic),
        "success_rate": float(np.mean([bool(f["is_success"]) for f in finals])),
        "mean_return": float(np.mean(returns)),
        "metrics": metrics,
        "ever": {k: float(np.mean(v)) for k, v in ever.items()},
        "physics_errors": int(sum(bool(f.get("physics_error")) for f in finals)),
    }
