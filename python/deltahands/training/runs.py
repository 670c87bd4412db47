"""Reading a finished run directory of either backend: its model, its policy, and its
evaluation on held-out seeds (``deltahands evaluate``)."""

from __future__ import annotations

import json
import os

import numpy as np

from ..errors import ArgumentError
from .evaluation import HELD_OUT_SEED, evaluate_config


def _one_env(cfg):
    from ..sb3 import make_vec_env

    return make_vec_env(cfg["env_id"], num_envs=1, seed=0, **cfg.get("env", {}))


def load_run(run_dir: str):
    """SB3's trained model and VecNormalize statistics (with a fresh one-env venv), from
    `model.zip` and `vecnormalize.pkl`: both are unpickled, which runs code from the files,
    so only for runs you made or trust (continuing to train one in SB3, converting one).
    Evaluating and replaying use `load_actor`, which loads no pickle."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = read_config(run_dir)
    model = PPO.load(os.path.join(run_dir, "model.zip"), device="cpu")
    norm = VecNormalize.load(os.path.join(run_dir, "vecnormalize.pkl"), _one_env(cfg))
    norm.training = False
    norm.norm_reward = False
    return cfg, model, norm


def read_config(run_dir: str) -> dict:
    """A run directory's `config.yaml`, read safely (YAML without tags: no code)."""
    from .config import read_yaml_file

    path = os.path.join(run_dir, "config.yaml")
    if not os.path.isfile(path):
        raise ArgumentError(f"argument `run_dir`: {run_dir!r} holds no config.yaml (not a run directory)")
    cfg = read_yaml_file(path, "run config")
    if not isinstance(cfg, dict) or "env_id" not in cfg:
        raise ArgumentError(f"argument `run_dir`: {run_dir!r}: config.yaml is not a training config")
    return cfg


def load_actor(run_dir: str, deterministic: bool = True, trust_pickles: bool = False):
    """The config and the policy ``act(obs (n, d)) -> actions (n, k)`` of a finished run of
    either backend, loading no pickle: the SB3 backend's `policy.safetensors` and
    `policy.json` (`deltahands.training.policy_files`), or, when ``summary.json`` says
    ``backend: rllib``, the RLlib checkpoint (`deltahands.training.rllib.load_policy`). A run
    with only SB3's pickled `model.zip` is refused (loading a pickle runs code from the
    file); `python -m deltahands.tools.convert_run RUN_DIR` converts a run you trust. An
    RLlib run's checkpoint holds pickles too: it is loaded only with `trust_pickles`
    (`--trust-pickles`), for runs you made or trust."""
    from . import policy_files

    summary = os.path.join(run_dir, "summary.json")
    if os.path.isfile(summary):
        with open(summary) as f:
            backend = json.load(f).get("backend", "sb3")
        if backend == "rllib":
            if not trust_pickles:
                raise ArgumentError(
                    f"argument `run_dir`: {run_dir!r} is an RLlib run, whose checkpoint RLlib loads by unpickling "
                    "(it can run code); for a run you made or trust, pass --trust-pickles (trust_pickles=True)"
                )
            from .rllib import load_policy

            cfg, policy = load_policy(run_dir)
            return cfg, lambda obs: policy(obs, deterministic=deterministic)
    cfg = read_config(run_dir)
    if policy_files.has_policy(run_dir):
        return cfg, policy_files.load_actor(run_dir, deterministic)
    if os.path.isfile(os.path.join(run_dir, "model.zip")):
        raise ArgumentError(
            f"argument `run_dir`: {run_dir!r} holds only SB3's model.zip, which is loaded by unpickling (it can run "
            "code); if you trust it, convert it once: python -m deltahands.tools.convert_run RUN_DIR"
        )
    raise ArgumentError(
        f"argument `run_dir`: {run_dir!r} holds no trained policy (policy.safetensors; an unfinished run has only "
        "checkpoint/)"
    )


def evaluate_run(
    run_dir: str,
    episodes: int = 100,
    seed: int = HELD_OUT_SEED,
    deterministic: bool = True,
    trust_pickles: bool = False,
) -> dict:
    """Run a trained run's policy (its model, normalisation statistics and config) for one
    episode on each of the seeds `seed`, `seed + 1`, ... (`deltahands.training.evaluation`,
    in batches of at most the config's `num_envs` envs) and return the success rate, the
    mean return (the env's own reward), the task's metrics and, per boolean info key, the
    fraction of episodes in which it was true at some step (for the cloth, `pinched` is the
    pinch rate)."""
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ArgumentError(f"argument `episodes`: expected an integer >= 1, got {episodes!r}")
    cfg, act = load_actor(run_dir, deterministic, trust_pickles)
    r = evaluate_config(act, cfg, int(episodes), int(seed), batch=int(cfg.get("num_envs", 64)))
    return {
        "run_dir": os.path.abspath(run_dir),
        "env_id": cfg["env_id"],
        "hand": cfg.get("env", {}).get("hand"),
        "control": cfg.get("env", {}).get("control"),
        "episodes": r.episodes,
        "seed": int(seed),
        "deterministic": bool(deterministic),
        "success_rate": r.success_rate,
        "mean_return": float(np.mean(r.returns)),
        "metrics": r.metrics,
        "ever": {k: float(np.mean(v)) for k, v in r.ever.items()},
        "physics_errors": r.physics_errors,
    }
