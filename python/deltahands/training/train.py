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
import os
import time
from importlib import resources

import numpy as np
import yaml

from .. import tasks
from ..errors import ArgumentError, ConfigError
from . import checkpoints, policy_files
from . import config as train_config
from .artifacts import plot_curve, write_summary
from .evaluation import evaluate_config, model_actor


def load_config(path: str | None = None, overrides: dict | None = None, task: str = "cube") -> dict:
    """A config from `path`, or the shipped config of `task` (a name in
    `deltahands.tasks`), with dotted-key overrides (`set_dotted`)."""
    if path is None:
        text = resources.files("deltahands.configs").joinpath(tasks.get(task).train_config).read_text()
        where = f"the shipped {task} config"
        cfg = train_config.parse_yaml(text, where)
    else:
        if not os.path.exists(path):
            raise ArgumentError(f"argument `config`: no such file {path!r}")
        where = f"config {path!r}"
        cfg = train_config.read_yaml_file(path, "config")
    if overrides:
        where += f" with overrides {', '.join(overrides)}"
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


def _make_env(cfg, seed, num_envs=None):
    from ..sb3 import make_vec_env

    return make_vec_env(cfg["env_id"], num_envs=num_envs or cfg["num_envs"], seed=seed, **cfg.get("env", {}))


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
    hand, control = env.get("hand", entry.defaults()["hand"]), env.get("control", entry.defaults()["control"])
    name = demos.dataset_name(entry.name, hand, control)
    path = os.path.join(run_dir, "demos", *name.split("/"))
    if not os.path.isfile(os.path.join(path, "deltahands.json")):
        kw = {k: v for k, v in env.items() if k not in ("hand", "control")}
        demos.record(
            entry.name,
            hand,
            control,
            episodes=int(d["episodes"]),
            out=os.path.join(run_dir, "demos"),
            seed=int(d["seed"]),
            env_kwargs=kw,
            noise=float(d["noise"]),
            progress=progress,
        )
    return demos.load(path)


class _Run:
    """What the steps of one training run share: its config, directories, envs, aids,
    model and learning curve."""

    def __init__(self, cfg: dict, run_dir: str, resume: bool, log, checkpoint_step: int | None = None):
        from . import aids

        self.checkpoint_step = checkpoint_step
        self.cfg, self.run_dir, self.resume = cfg, run_dir, resume
        self.say = log or (lambda m: None)
        self.ckpt_dir = os.path.join(run_dir, "checkpoint")
        self.a = aids.settings(cfg)
        self.seed = int(cfg["seed"])
        self.gamma = train_config.setting(cfg, "ppo.gamma")
        self.ev = cfg["eval"]
        self.key = tasks.get(cfg["env_id"]).curve.key
        self.curve: list[dict] = []
        self.aid_report: dict = {}
        self.wall0 = 0.0
        self.t0 = time.time()
        self.ck = None
        self.demo = self.starts = self.states = None
        self.native = self.venv = self.model = None

    def wall(self) -> float:
        return self.wall0 + time.time() - self.t0


#: What a run writes into its directory; `force` removes these and nothing else.
RUN_FILES = (
    "config.yaml",
    "summary.json",
    "eval.csv",
    "progress.csv",
    "learning_curve.png",
    "model.zip",
    "vecnormalize.pkl",
    "policy.safetensors",
    "policy.json",
    "checkpoint",
    "demos",
)


def _start_run_dir(run: _Run, force: bool) -> None:
    """The run directory: its config for a new run, its checkpoint for a resumed one. A
    finished run (its summary.json) is never overwritten without `force`, nor an unfinished
    one (its checkpoint) started over."""
    import glob
    import shutil

    d = run.run_dir
    finished = os.path.isfile(os.path.join(d, "summary.json"))
    unfinished = checkpoints.exists(run.ckpt_dir)
    if os.path.isfile(os.path.join(run.ckpt_dir, "state.pkl")) and run.resume:
        raise ArgumentError(
            f"argument `resume`: {d!r} has a checkpoint of the old pickled format (checkpoint/state.pkl), which is "
            "not loaded (unpickling can run code); start the run again with --force"
        )
    if run.resume:
        if finished:
            raise ArgumentError(
                f"argument `resume`: {d!r} is a finished run (summary.json); there is nothing to resume"
            )
        if not unfinished:
            raise ArgumentError(f"argument `resume`: {d!r} has no checkpoint to resume (checkpoint/latest.json)")
    elif (finished or unfinished) and not force:
        what = "a finished run (summary.json)" if finished else "an unfinished run (checkpoint/)"
        hint = "" if finished else f"; continue it with `deltahands train --resume {d}`"
        raise ArgumentError(f"argument `run_dir`: {d!r} holds {what}; pass --force (force=True) to replace it{hint}")
    elif force:
        for name in RUN_FILES + tuple(os.path.basename(p) for p in glob.glob(os.path.join(d, "events.out.tfevents.*"))):
            path = os.path.join(d, name)
            if os.path.isdir(path):
                shutil.rmtree(path)
            elif os.path.exists(path):
                os.remove(path)
    os.makedirs(d, exist_ok=True)
    if not run.resume:
        with open(os.path.join(run.run_dir, "config.yaml"), "w") as f:
            yaml.safe_dump(run.cfg, f)


def _training_envs(run: _Run, progress_bar: bool) -> None:
    """The native vector env, the demonstrations and start-state curriculum of the aids,
    and the normalised, monitored env PPO trains on."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from . import aids

    cfg, a = run.cfg, run.a
    run.native = _make_env(cfg, run.seed)
    if aids.any_enabled(a):
        run.demo = _demos(cfg, a, run.run_dir, progress_bar)
        run.say(
            f"demonstrations: {len(run.demo.lengths)} episodes, {len(run.demo.observations)} steps, scripted success "
            f"{100 * run.demo.summary['success_rate']:.0f}% (noise {run.demo.summary.get('noise', 0.0)})"
        )
    inner = run.native
    if a["curriculum"]["enabled"]:
        from .demos import replay_states

        c = a["curriculum"]
        run.states = replay_states(
            run.demo, points=c["points"], episodes=int(c["episodes"]), env_kwargs={"max_episode_steps": None}
        )
        run.starts = aids.demo_starts(
            run.native, run.states, float(c["fraction"]), float(c["anneal_timesteps"]), seed=run.seed
        )
        inner = run.starts
        run.say(
            f"curriculum: {len(run.states)} start states, fraction {c['fraction']} annealed over "
            f"{c['anneal_timesteps']:g} env steps"
        )
    run.venv = VecNormalize(
        VecMonitor(inner),
        norm_obs=train_config.setting(cfg, "normalize.obs"),
        norm_reward=train_config.setting(cfg, "normalize.reward"),
        clip_obs=train_config.setting(cfg, "normalize.clip_obs"),
        gamma=run.gamma,
    )


def _restore_checkpoint(run: _Run) -> None:
    """The model, optimiser, normalisation, env states, generators and curve of the latest
    checkpoint (`deltahands.training.checkpoints`: verified, and nothing unpickled)."""
    import torch
    from stable_baselines3 import PPO

    tensors, arrays, st, step = checkpoints.load(run.ckpt_dir, run.checkpoint_step)
    model = run.model = PPO("MlpPolicy", run.venv, seed=run.seed, device="cpu", **train_config.sb3_ppo_kwargs(run.cfg))
    try:
        model.policy.load_state_dict(tensors["policy"])
        model.policy.optimizer.load_state_dict(checkpoints.optimizer_from_files(tensors["optimizer"], st["optimizer"]))
    except (RuntimeError, KeyError, ValueError) as e:
        raise checkpoints.CheckpointError(
            f"the checkpoint at step {step} does not fit this run's config (its network or optimiser differs: {e})"
        ) from None
    model.num_timesteps, model._n_updates = int(st["num_timesteps"]), int(st["n_updates"])
    for i in range(run.native.num_envs):
        run.native.set_state(i, arrays[f"env_state_{i}"].tobytes())
    venv = run.venv
    venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = arrays["obs_mean"], arrays["obs_var"], st["obs_count"]
    venv.ret_rms.mean, venv.ret_rms.var, venv.ret_rms.count = arrays["ret_mean"], arrays["ret_var"], st["ret_count"]
    venv.returns, venv.old_obs = arrays["returns"], arrays["old_obs"]
    model._last_obs, model._last_episode_starts = arrays["last_obs"], arrays["last_episode_starts"]
    torch.set_rng_state(torch.from_numpy(arrays["torch_rng"].copy()))
    np.random.set_state(checkpoints.numpy_rng_from_files(arrays["numpy_rng"], st["numpy_rng"]))
    if run.starts is not None:
        run.starts.rng.bit_generator.state = st["starts"]["rng"]
        run.starts.t, run.starts.started = st["starts"]["t"], st["starts"]["started"]
    run.ck = st
    run.curve, run.aid_report, run.wall0 = st["curve"], st["aids"], st["wall_time"]
    run.say(f"resuming {run.run_dir} at {model.num_timesteps} env steps")


def _checkpoint_files(run: _Run, model, snap: dict) -> tuple[dict, dict, dict]:
    """A snapshot (`_snapshot`) as the checkpoint's tensors, arrays and JSON."""
    opt_tensors, opt_meta = checkpoints.optimizer_to_files(model.policy.optimizer)
    rng_keys, rng_meta = checkpoints.numpy_rng_to_files(snap["numpy_rng"])
    arrays = {
        "obs_mean": snap["obs_rms"].mean,
        "obs_var": snap["obs_rms"].var,
        "ret_mean": np.asarray(snap["ret_rms"].mean, np.float64),
        "ret_var": np.asarray(snap["ret_rms"].var, np.float64),
        "returns": snap["returns"],
        "old_obs": snap["old_obs"],
        "last_obs": snap["last_obs"],
        "last_episode_starts": snap["last_episode_starts"],
        "torch_rng": snap["torch_rng"].numpy(),
        "numpy_rng": rng_keys,
    }
    for i, b in enumerate(snap["env_states"]):
        arrays[f"env_state_{i}"] = np.frombuffer(b, np.uint8)
    st = {k: snap[k] for k in ("num_timesteps", "curve", "eval_next", "ckpt_next", "aids", "wall_time")}
    st.update(
        n_updates=int(model._n_updates),
        obs_count=float(snap["obs_rms"].count),
        ret_count=float(snap["ret_rms"].count),
        numpy_rng=rng_meta,
        optimizer=opt_meta,
        starts=None
        if snap["starts"] is None
        else {"rng": snap["starts"][0], "t": snap["starts"][1], "started": snap["starts"][2]},
    )
    tensors = {
        "policy": {k: v.detach().cpu().contiguous() for k, v in model.policy.state_dict().items()},
        "optimizer": opt_tensors,
    }
    return tensors, arrays, st


def _new_model(run: _Run, verbose: int) -> None:
    """A fresh PPO model, its normalisation seeded from the demos and behaviour-cloned on
    them when the aids say so."""
    from stable_baselines3 import PPO

    from . import aids

    run.model = PPO(
        "MlpPolicy", run.venv, seed=run.seed, device="cpu", verbose=verbose, **train_config.sb3_ppo_kwargs(run.cfg)
    )
    if run.demo is not None:
        aids.seed_normalization(run.venv, run.demo, run.gamma)
    if run.a["bc"]["enabled"]:
        b = run.a["bc"]
        t_bc = time.time()
        bc = run.aid_report["bc"] = aids.behaviour_clone(
            run.model,
            run.venv,
            run.demo,
            int(b["epochs"]),
            int(b["batch_size"]),
            float(b["learning_rate"]),
            bool(b["value"]),
            run.gamma,
            log_std=b["log_std"],
            seed=run.seed,
        )
        bc["wall_time_s"] = time.time() - t_bc
        run.say(
            f"behaviour cloning: {b['epochs']} epochs on {bc['samples']} steps, nll "
            f"{bc['nll_first']:.2f} -> {bc['nll_last']:.2f}"
        )


def _callbacks(run: _Run, callback, stop: dict):
    """The evaluation callback, the aids' BC-during-PPO, the caller's callbacks and the
    checkpoint saver (last, so that it sees every other callback's state)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from . import aids

    ev, every_ckpt = run.ev, int(train_config.setting(run.cfg, "checkpoint.every_timesteps"))
    every_s = float(train_config.setting(run.cfg, "checkpoint.every_seconds"))

    class Evaluate(BaseCallback):
        def __init__(self, next_at):
            super().__init__()
            self.next = next_at

        def _on_step(self):
            if self.num_timesteps >= self.next:
                self.next += ev["every_timesteps"]
                r = evaluate_config(model_actor(self.model, run.venv), run.cfg, ev["episodes_during"], ev["seed"])
                s, d = r.success_rate, r.curve_value
                point = {"timesteps": int(self.num_timesteps), "success_rate": s, run.key: d, "wall_time": run.wall()}
                run.curve.append(point)
                self.logger.record("eval/success_rate", s)
                self.logger.record(f"eval/{run.key}", d)
            return True

    class Checkpoint(BaseCallback):
        """Keeps the state as of the last PPO update (the start of each rollout) and saves
        it every `every_ckpt` env steps and when a signal stops the run."""

        def __init__(self, next_at):
            super().__init__()
            self.next = next_at
            self.snap = None
            self.saved_at = time.time()

        def _on_rollout_start(self):
            self.snap = _snapshot(run, self.model, evaluator.next, self.next)
            by_steps = self.model.num_timesteps >= self.next and self.model.num_timesteps > 0
            by_time = time.time() - self.saved_at >= every_s and self.model.num_timesteps > 0
            if by_steps:
                self.next += every_ckpt
                self.snap["ckpt_next"] = self.next
            if by_steps or by_time:
                self.save()

        def save(self):
            tensors, arrays, st = _checkpoint_files(run, self.model, self.snap)
            checkpoints.save(run.ckpt_dir, self.snap["num_timesteps"], tensors, arrays, st)
            self.saved_at = time.time()

        def _on_step(self):
            return stop["signal"] is None

    evaluator = Evaluate(run.ck["eval_next"] if run.ck else 0)
    saver = Checkpoint(run.ck["ckpt_next"] if run.ck else every_ckpt)
    callbacks = [evaluator]
    if run.a["bc_during"]["enabled"]:
        b = run.a["bc_during"]
        lr = float(train_config.setting(run.cfg, "ppo.learning_rate"))
        callbacks.append(
            aids.bc_during_callback(
                run.demo,
                run.venv,
                float(b["coef"]),
                int(b["steps"]),
                int(b["batch_size"]),
                float(b["anneal_timesteps"]),
                lr,
                seed=run.seed,
            )  # fmt: skip
        )
    if callback is not None:
        callbacks += list(callback) if isinstance(callback, (list, tuple)) else [callback]
    callbacks.append(saver)
    return callbacks, saver


def _snapshot(run: _Run, model, eval_next: int, ckpt_next: int) -> dict:
    """Everything a resumed run needs, as of now (the start of a rollout)."""
    import torch

    venv, starts = run.venv, run.starts
    return {
        "num_timesteps": int(model.num_timesteps),
        "env_states": [run.native.get_state(i) for i in range(run.native.num_envs)],
        "obs_rms": copy.deepcopy(venv.obs_rms),
        "ret_rms": copy.deepcopy(venv.ret_rms),
        "returns": venv.returns.copy(),
        "old_obs": venv.old_obs.copy(),
        "last_obs": model._last_obs.copy(),
        "last_episode_starts": model._last_episode_starts.copy(),
        "torch_rng": torch.get_rng_state(),
        "numpy_rng": np.random.get_state(),
        "starts": (copy.deepcopy(starts.rng.bit_generator.state), starts.t, starts.started)
        if starts is not None
        else None,
        "curve": copy.deepcopy(run.curve),
        "eval_next": eval_next,
        "ckpt_next": ckpt_next,
        "aids": copy.deepcopy(run.aid_report),
        "wall_time": run.wall(),
    }


def _learn(run: _Run, callbacks, progress_bar: bool, stop: dict) -> None:
    """PPO's learning loop, with SIGINT and SIGTERM turned into a stop at the next step."""
    import signal
    import threading

    def on_signal(signum, frame):
        stop["signal"] = signum

    old = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, on_signal)
    run.t0 = time.time()
    try:
        remaining = int(run.cfg["total_timesteps"]) - (run.model.num_timesteps if run.resume else 0)
        run.model.learn(
            max(0, remaining), callback=callbacks, progress_bar=progress_bar, reset_num_timesteps=not run.resume
        )
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _finish(run: _Run) -> dict:
    """The final evaluation, the model and statistics, the learning curve and the summary."""
    cfg, model, venv, ev = run.cfg, run.model, run.venv, run.ev
    wall = run.wall()
    r = evaluate_config(model_actor(model, venv), cfg, ev["episodes_final"], ev["seed"])
    s, d, metrics = r.success_rate, r.curve_value, r.metrics
    run.curve.append({"timesteps": int(model.num_timesteps), "success_rate": s, run.key: d, "wall_time": wall})
    model.save(os.path.join(run.run_dir, "model.zip"))
    venv.save(os.path.join(run.run_dir, "vecnormalize.pkl"))
    policy_files.save_policy(run.run_dir, model, venv)
    with open(os.path.join(run.run_dir, "eval.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(run.curve[0]))
        w.writeheader()
        w.writerows(run.curve)
    env = cfg.get("env", {})
    title = f"{cfg['env_id'].split('/')[-1]}, {env.get('hand')}, {env.get('control')}"
    plot_curve(run.curve, os.path.join(run.run_dir, "learning_curve.png"), title, cfg["env_id"])
    report = run.aid_report
    if run.starts is not None:
        report["curriculum"] = {"start_states": len(run.states), "episodes_started_from_demos": int(run.starts.started)}
    if run.demo is not None:
        keep = ("episodes", "success_rate", "noise", "latent_fit_error_m")
        report["demos"] = {k: run.demo.summary[k] for k in keep if k in run.demo.summary}
    aids_on = {k: bool(run.a[k]["enabled"]) for k in ("bc", "bc_during", "curriculum")}
    summary = write_summary(
        run.run_dir, cfg, s, metrics, int(model.num_timesteps), wall, aids=aids_on, aid_report=report
    )
    venv.close()
    return summary


def train(
    cfg: dict,
    run_dir: str,
    progress_bar: bool = True,
    verbose: int = 0,
    callback=None,
    resume: bool = False,
    log=None,
    force: bool = False,
    keep_checkpoint: bool = False,
    checkpoint_step: int | None = None,
) -> dict:
    """Train PPO as `cfg` says into `run_dir` and return the summary. `callback`: an extra
    SB3 callback (or list of them) run after the evaluation callback (the benchmark's
    suite-wide progress bar uses it); None changes nothing.

    Training aids (`cfg["aids"]`, see `deltahands.training.aids`) are off unless the config turns
    them on. Every `checkpoint.every_timesteps` env steps, and on SIGINT or SIGTERM, the run
    saves a checkpoint (`run_dir/checkpoint/`: model and optimiser, normalisation, step
    count, random generators, the training envs' states and the learning curve so far,
    all as of the last PPO update) and, on a signal, raises `Interrupted`. With `resume`
    it continues from the checkpoint: the evaluations and the final step count are those of
    an uninterrupted run. A finished run in `run_dir` is refused unless `force` (which
    removes its files first); the checkpoint is removed once the final model is written,
    unless `keep_checkpoint`; `checkpoint_step` resumes from an older checkpoint than the
    latest (when the latest is torn, its error names the last good one). The env is built
    once before anything is written, so a bad hand or env argument leaves no folder behind."""
    import torch
    from stable_baselines3.common.logger import configure

    train_config.check(cfg)
    torch.set_num_threads(1)
    run = _Run(cfg, run_dir, resume, log, checkpoint_step)
    _make_env(cfg, run.seed, 1).close()  # a bad hand or env argument raises here, before any file
    _start_run_dir(run, force)
    _training_envs(run, progress_bar)
    if resume:
        _restore_checkpoint(run)
    else:
        _new_model(run, verbose)
    run.model.set_logger(configure(run_dir, ["csv", "tensorboard"]))
    stop = {"signal": None}
    callbacks, saver = _callbacks(run, callback, stop)
    _learn(run, callbacks, progress_bar, stop)
    if stop["signal"] is not None:
        saver.save()
        run.venv.close()
        raise Interrupted(
            f"stopped by signal {stop['signal']} at {saver.snap['num_timesteps']} env steps; checkpoint in "
            f"{run.ckpt_dir}; continue with `deltahands train --resume {run_dir}`"
        )
    summary = _finish(run)
    if not keep_checkpoint and os.path.isdir(run.ckpt_dir):
        import shutil

        shutil.rmtree(run.ckpt_dir)
    return summary
