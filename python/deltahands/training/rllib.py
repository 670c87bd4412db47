"""Training on Ray RLlib, on a local or multi-node Ray cluster (``pip install -e '.[rllib]'``;
docs/rllib.md).

Importing this module registers every task of `deltahands.tasks` with
``ray.tune.register_env`` under its Gymnasium id, so that ``config.environment(
"DeltaHands/CubeReposition-v0")`` works on remote env runners, which never import
``deltahands`` themselves. The creator (`make_env`) imports the package inside the worker and
returns:

- called with ``num_envs`` (RLlib's ``gym_env_vectorize_mode="vector_entry_point"``, what
  `ppo_config` sets): the native vector env, one Rust batch per env runner, in Gymnasium's
  NEXT_STEP autoreset mode, the mode RLlib's env runners assume (in same-step mode every
  episode would lose its last step), its seeds spread so that no two runners share one
  (`RunnerSeeds`);
- called without (RLlib's default ``"sync"`` mode, one creator call per sub-env): the single
  env through ``gymnasium.make``.

Either way the rayon pool has ``num_threads=1`` (one env runner is one CPU of Ray's) and torch
runs on 1 thread, unless the env config says otherwise.

`ppo_config` builds RLlib's ``PPOConfig`` from the task YAML that ``deltahands train`` uses;
`train` trains it and writes the run directory the SB3 backend writes; `load_policy` loads
the deterministic policy of such a run without a Ray cluster.
"""

from __future__ import annotations

import csv
import functools
import math
import os
import time

import gymnasium as gym
import numpy as np
import yaml

from .. import tasks
from ..errors import ArgumentError, ConfigError, MissingExtraError
from .artifacts import plot_curve, write_summary
from .config import setting
from .evaluation import evaluate_config

try:
    import ray
    from ray.tune import register_env as _register_env
except ImportError as exc:
    raise MissingExtraError(
        "deltahands.training.rllib needs Ray RLlib and torch, the [rllib] extra: pip install "
        f"'deltahands[rllib]' (docs/rllib.md); {exc}",
        name=exc.name,
    ) from None

#: The env runners' autoreset mode (a `gymnasium.vector.AutoresetMode` value).
AUTORESET_MODE = "NextStep"

#: The task YAML's ``ppo:`` keys (stable-baselines3's names) and RLlib's
#: ``PPOConfig.training`` argument each sets; ``n_steps``, ``clip_range_vf`` and
#: ``policy_kwargs`` are mapped apart (`rllib_settings`).
PPO_KEYS = {
    "learning_rate": "lr",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
    "n_epochs": "num_epochs",
    "batch_size": "minibatch_size",
}
#: The ``AlgorithmConfig`` methods that a config's ``rllib:`` section may call, with
#: RLlib's own argument names (applied after the mapped settings).
RLLIB_SECTIONS = (
    "environment",
    "env_runners",
    "training",
    "learners",
    "rl_module",
    "debugging",
    "reporting",
    "fault_tolerance",
    "resources",
)
#: Where a checkpoint keeps the policy network and the observation filter.
MODULE_PATH = os.path.join("learner_group", "learner", "rl_module", "default_policy")
FILTER_PATH = os.path.join("env_runner", "env_to_module_connector", "MeanStdFilter")


def make_env(env_id: str, env_config=None):
    """The env of `env_id` for an RLlib env runner: the native vector env in NEXT_STEP mode
    when `env_config` has ``num_envs`` (RLlib's vector entry point adds it), else the single
    env through ``gymnasium.make``. The other keys of `env_config` are the env's arguments."""
    import deltahands  # noqa: F401  (registers the Gymnasium ids in this worker)

    kwargs = dict(env_config or {})
    num_envs = kwargs.pop("num_envs", None)
    kwargs.setdefault("num_threads", 1)
    _one_torch_thread()
    if num_envs is None:
        return gym.make(env_id, **kwargs)
    mode = kwargs.pop("autoreset_mode", AUTORESET_MODE)
    if str(getattr(mode, "value", mode)) != AUTORESET_MODE:
        raise ArgumentError(
            f"argument `autoreset_mode`: RLlib's env runners need {AUTORESET_MODE!r} (next-step autoreset), got "
            f"{mode!r}"
        )
    return RunnerSeeds(
        gym.make_vec(
            env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", autoreset_mode=AUTORESET_MODE, **kwargs
        )
    )


class RunnerSeeds(gym.vector.VectorWrapper):
    """Env i of a runner's batch seeded ``seed * num_envs + i``. RLlib resets env runner k's
    vector env with ``seed + k``, and the native batch seeds env i with ``seed + i``: runners
    k and k + 1 would share all but one of their envs' seeds, and so their episodes' starts.
    With this, runner k's batch is slice k of one batch of ``(K + 1) * num_envs`` envs seeded
    ``seed * num_envs`` (slice 0 is the driver's, which samples only with 0 env runners)."""

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seed = int(seed) * self.num_envs % 2**63
        return self.env.reset(seed=seed, options=options)


def _one_torch_thread():
    import sys

    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def register_envs() -> list[str]:
    """Register every task's id with ``ray.tune.register_env``; returns the ids. Done on
    import of this module; call it again after registering a task of your own."""
    ids = []
    for entry in tasks.entries():
        # A partial of a module-level function pickles by reference: unpickling it in a
        # worker imports deltahands.training.rllib, and with it the package.
        _register_env(entry.id, functools.partial(make_env, entry.id))
        ids.append(entry.id)
    return ids


def _envs_per_runner(cfg: dict, num_env_runners: int) -> int:
    """The config's ``num_envs`` split over the env runners (rounded up)."""
    return max(1, math.ceil(int(cfg["num_envs"]) / max(1, num_env_runners)))


def _ppo_fields(cfg: dict):
    """The config's `ppo` section split into what RLlib maps: the PPO keys, the policy
    keyword arguments, the rollout fragment, the value clip and the hidden layers; a key
    with no RLlib counterpart is a ConfigError."""
    ppo = dict(cfg["ppo"])
    policy = dict(ppo.pop("policy_kwargs", None) or {})
    n_steps = int(ppo.pop("n_steps"))
    vf_clip = ppo.pop("clip_range_vf", None)
    unknown = sorted(set(ppo) - set(PPO_KEYS))
    if unknown:
        raise ConfigError(
            f"config: ppo key(s) {', '.join(unknown)} have no RLlib counterpart here; allowed: "
            f"{', '.join(sorted(PPO_KEYS) + ['n_steps', 'policy_kwargs', 'clip_range_vf'])}; set RLlib's own "
            "arguments in the `rllib:` section"
        )
    bad = sorted(set(policy) - {"net_arch", "log_std_init"})
    if bad:
        raise ConfigError(
            f"config: ppo.policy_kwargs key(s) {', '.join(bad)} have no RLlib counterpart here; allowed: "
            "log_std_init, net_arch"
        )
    hidden = policy.get("net_arch", setting(cfg, "ppo.policy_kwargs.net_arch"))
    if isinstance(hidden, dict):
        if hidden.get("pi") != hidden.get("vf"):
            raise ConfigError(
                "config: ppo.policy_kwargs.net_arch: RLlib's default model has one hidden-layer list for the "
                "policy and the value network; give a list"
            )
        hidden = hidden["pi"]
    return ppo, policy, n_steps, vf_clip, hidden


def rllib_settings(cfg: dict, num_env_runners: int = 0) -> dict:
    """The ``PPOConfig`` method arguments that the task YAML `cfg` maps to, as plain data:
    ``{method: {argument: value}}`` with RLlib's names, the config's ``rllib:`` section applied
    last. Environment: ``env_id`` and ``env``; ``num_envs`` split over the env runners;
    ``seed``; ``normalize.obs`` and ``clip_obs`` as RLlib's ``MeanStdFilter``. PPO: see
    `PPO_KEYS`; ``n_steps`` is the rollout fragment, and the train batch ``n_steps`` times the
    envs; ``policy_kwargs.net_arch`` the hidden layers of separate policy and value networks
    (tanh, as SB3's MlpPolicy); ``log_std_init`` a state-independent log std set after
    building (as SB3's); no value clipping and no KL penalty (as SB3's PPO). Not mapped:
    ``normalize.reward`` (RLlib has no reward normaliser)."""
    if isinstance(num_env_runners, bool) or not isinstance(num_env_runners, int) or num_env_runners < 0:
        raise ArgumentError(
            f"argument `num_env_runners`: expected an integer >= 0 (0: sample in the driver), got {num_env_runners!r}"
        )
    for key in ("env_id", "num_envs", "seed", "ppo"):
        if key not in cfg:
            raise ConfigError(f"config: missing key `{key}` (see the shipped configs, deltahands/configs/)")
    ppo, policy, n_steps, vf_clip, hidden = _ppo_fields(cfg)
    per_runner = _envs_per_runner(cfg, num_env_runners)
    batch = n_steps * per_runner * max(1, num_env_runners)
    if int(setting(cfg, "ppo.batch_size")) > batch:
        raise ConfigError(
            f"config: ppo.batch_size ({setting(cfg, 'ppo.batch_size')}) must be at most the train batch, "
            f"ppo.n_steps x num_envs ({n_steps} x {per_runner * max(1, num_env_runners)} = {batch})"
        )
    training = {PPO_KEYS[k]: v for k, v in ppo.items() if k in PPO_KEYS}
    training.update(
        train_batch_size_per_learner=batch,
        vf_clip_param=float("inf") if vf_clip is None else float(vf_clip),
        use_kl_loss=False,
    )
    out = {
        # The env clips finite actions to its box [-1, 1] itself, which is all that RLlib's
        # per-env unsquashing would do to them (at an eighth of the sampling time).
        "environment": {
            "env": cfg["env_id"],
            "env_config": dict(cfg.get("env", {}) or {}),
            "normalize_actions": False,
            "clip_actions": False,
        },
        "env_runners": {
            "num_env_runners": num_env_runners,
            "num_envs_per_env_runner": per_runner,
            "gym_env_vectorize_mode": "vector_entry_point",
            "rollout_fragment_length": n_steps,
            "num_cpus_per_env_runner": 1,
        },
        "training": training,
        "rl_module": {
            "model_config": {
                "fcnet_hiddens": list(hidden),
                "fcnet_activation": "tanh",
                "vf_share_layers": False,
                "free_log_std": "log_std_init" in policy,
            }
        },
        "debugging": {"seed": int(cfg["seed"])},
        # Not RLlib arguments: what ppo_config builds as objects.
        "observation_filter": {"clip_by_value": float(setting(cfg, "normalize.clip_obs"))}
        if setting(cfg, "normalize.obs")
        else None,
        "log_std_init": policy.get("log_std_init"),
    }
    extra = cfg.get("rllib", {}) or {}
    if not isinstance(extra, dict) or any(m not in RLLIB_SECTIONS or not isinstance(v, dict) for m, v in extra.items()):
        raise ConfigError(
            "config: `rllib:` maps PPOConfig methods to their arguments; allowed methods: "
            f"{', '.join(RLLIB_SECTIONS)}; got {extra!r}"
        )
    for method, kwargs in extra.items():
        if method == "rl_module" and "model_config" in kwargs:
            out["rl_module"]["model_config"].update(kwargs["model_config"])
            kwargs = {k: v for k, v in kwargs.items() if k != "model_config"}
        out.setdefault(method, {}).update(kwargs)
    return out


def ppo_config(cfg: dict, num_env_runners: int = 0):
    """RLlib's ``PPOConfig`` (new API stack, torch) for the task YAML `cfg` (see
    `rllib_settings` for the mapping) with `num_env_runners` remote env runners (0: the
    driver samples). Build it with ``.build_algo()``."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    s = rllib_settings(cfg, num_env_runners)
    config = PPOConfig().framework("torch")
    filt = s.pop("observation_filter")
    log_std = s.pop("log_std_init")
    if log_std is not None:
        config = config.callbacks(on_algorithm_init=functools.partial(_set_log_std, float(log_std)))
    if filt is not None:
        s["env_runners"]["env_to_module_connector"] = functools.partial(_observation_filter, filt["clip_by_value"])
    s["rl_module"]["model_config"] = DefaultModelConfig(**s["rl_module"]["model_config"])
    for method, kwargs in s.items():
        try:
            config = getattr(config, method)(**kwargs)
        except TypeError as exc:
            raise ConfigError(f"config: PPOConfig.{method}(): {exc}") from None
    return config


def _observation_filter(clip, env=None, spaces=None, device=None):
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    return MeanStdFilter(clip_by_value=clip)


def _set_log_std(value: float, *, algorithm, **kwargs) -> None:
    """Start the state-independent log std at `value` (SB3's ``log_std_init``) in the learner
    and every env runner: RLlib's ``on_algorithm_init`` callback (a restored checkpoint's
    weights are loaded after it)."""

    def fill(learner):
        import torch

        with torch.no_grad():
            for module in learner.module.values():
                module.pi.log_std.fill_(value)

    algorithm.learner_group.foreach_learner(fill)
    algorithm.env_runner_group.sync_weights(
        from_worker_or_learner_group=algorithm.learner_group, inference_only=True, timeout_seconds=60.0
    )


class Policy:
    """The policy of an RLlib run: observations ``(n, d)`` -> actions ``(n, k)`` in
    [-1, 1] (by default deterministic, the Gaussian's mean), through RLlib's own observation filter and
    network. An `act(obs)` for `deltahands.training.evaluation` and the scripted-policy tools."""

    def __init__(self, module, obs_filter=None):
        self.module = module
        self.obs_filter = obs_filter

    def __call__(self, obs, deterministic: bool = True) -> np.ndarray:
        """Actions for `obs`: the Gaussian's mean, or with ``deterministic=False`` a sample
        of it (torch's global random state), clipped to the action box."""
        import torch

        o = np.asarray(obs, np.float32)
        if self.obs_filter is not None:
            o = np.asarray(self.obs_filter(o, update=False), np.float32)
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(o)})
            dist = self.module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            a = (dist.to_deterministic() if deterministic else dist).sample().numpy()
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    @classmethod
    def from_algorithm(cls, algo) -> Policy:
        """The current policy of a built algorithm (its learner's network, the merged
        filter statistics of its env runners)."""
        module = algo.get_module()
        state = algo.env_runner.get_state().get("env_to_module_connector", {}).get("MeanStdFilter")
        if state is None:
            return cls(module)
        connector = _filter_connector(module)
        connector.set_state(state)
        return cls(module, connector._filters[None])

    @classmethod
    def from_checkpoint(cls, path: str) -> Policy:
        """The policy of an RLlib algorithm checkpoint (``Algorithm.save_to_path``); needs
        no Ray cluster."""
        from ray.rllib.core.rl_module.rl_module import RLModule

        path = os.path.abspath(path)  # RLlib reads a relative path as a URI
        if not os.path.isdir(os.path.join(path, MODULE_PATH)):
            raise ArgumentError(f"argument `path`: {path!r} is not an RLlib PPO checkpoint (no {MODULE_PATH})")
        module = RLModule.from_checkpoint(os.path.join(path, MODULE_PATH))
        if not os.path.isdir(os.path.join(path, FILTER_PATH)):
            return cls(module)
        connector = _filter_connector(module)
        connector.restore_from_path(os.path.join(path, FILTER_PATH))
        return cls(module, connector._filters[None])


def _filter_connector(module):
    """RLlib's MeanStdFilter connector for the module's observation space; its per-agent
    filter ``_filters[None]`` is the callable ``(obs, update) -> filtered obs``."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    connector = MeanStdFilter()
    # Given to the constructor, the space is used before the filter's settings exist.
    connector.input_observation_space = module.observation_space
    return connector


def load_policy(run_dir: str):
    """The config and the deterministic `Policy` of a run directory written by `train`."""
    with open(os.path.join(run_dir, "config.yaml")) as f:
        cfg = yaml.safe_load(f)
    return cfg, Policy.from_checkpoint(os.path.join(run_dir, "checkpoint"))


def evaluate(policy, cfg: dict, episodes: int, seed: int) -> tuple[float, dict]:
    """Success rate and the task's metrics (`deltahands.tasks`) of `policy` on the held-out
    seeds `seed, seed + 1, ...`, one episode each (`deltahands.training.evaluation`, the
    evaluator of both backends)."""
    r = evaluate_config(policy, cfg, int(episodes), int(seed))
    return r.success_rate, r.metrics


def _cpus(settings: dict) -> tuple[float, str]:
    """The CPUs the env runners and the remote learners of `settings` claim, and who."""
    r, l = settings["env_runners"], settings.get("learners", {})  # noqa: E741
    runners = r["num_env_runners"] * r.get("num_cpus_per_env_runner", 1)
    learners = l.get("num_learners", 0)
    per_learner = l.get("num_cpus_per_learner", "auto")
    learners_cpus = learners * (1 if per_learner == "auto" else per_learner)
    who = f"{r['num_env_runners']} env runners" + (f" and {learners} learners" if learners else "")
    return runners + learners_cpus, who


def _connect(address: str | None, settings: dict) -> bool:
    """Connect to the cluster at `address` (None: start a local one); returns whether this
    call started the connection. Refuses a cluster without the CPUs for the env runners
    and learners, for which RLlib would wait for ever."""
    need, who = _cpus(settings)
    started = not ray.is_initialized()
    if started:
        if address is None:
            # address="local": a new Ray of its own even when a cluster runs on this machine
            # (without it, ray.init joins that one and refuses num_cpus).
            ray.init(address="local", num_cpus=max(math.ceil(need), os.cpu_count() or 1), include_dashboard=False)
        else:
            ray.init(address=address)
    free = ray.available_resources().get("CPU", 0.0)
    if need > free:
        if started:
            ray.shutdown()
        where = f"the cluster at {address}" if address else "the Ray cluster"
        raise ArgumentError(f"argument `num_env_runners`: {who} need {need:g} CPUs, {where} has {free:g} free")
    return started


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit="steps", dynamic_ncols=True)


def train(
    cfg: dict, run_dir: str, address: str | None = None, num_env_runners: int = 0, progress_bar: bool = True
) -> dict:
    """Train RLlib PPO as `cfg` (a task YAML) says, on the Ray cluster at `address` (None: a
    local one, shut down at the end; an already connected session is used as it is) with
    `num_env_runners` remote env runners (0: the driver samples), into `run_dir`. Writes what
    the SB3 backend writes: ``config.yaml``, ``eval.csv`` (the deterministic policy on
    ``eval.episodes_during`` held-out episodes every ``eval.every_timesteps`` env steps and on
    ``eval.episodes_final`` at the end), ``learning_curve.png`` and ``summary.json``; instead of
    SB3's files ``progress.csv`` (one row per iteration), ``rllib.yaml`` (the PPOConfig
    arguments) and ``checkpoint/`` (``Algorithm.save_to_path``: `load_policy` reads it, and
    ``Algorithm.from_checkpoint`` resumes it). Returns the summary."""
    settings = rllib_settings(cfg, num_env_runners)
    config = ppo_config(cfg, num_env_runners)
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "config.yaml"), "w") as f:
        yaml.safe_dump(cfg, f)
    with open(os.path.join(run_dir, "rllib.yaml"), "w") as f:
        yaml.safe_dump(settings, f)
    import torch

    torch.set_num_threads(1)
    started = _connect(address, settings)
    try:
        algo = config.build_algo()
        try:
            return _train_loop(algo, cfg, settings, run_dir, progress_bar)
        finally:
            algo.stop()
    finally:
        if started:
            ray.shutdown()


def _train_loop(algo, cfg, settings, run_dir, progress_bar) -> dict:
    # The nodes the env runners run on (the driver's when it samples itself).
    runner_nodes = algo.env_runner_group.foreach_env_runner(
        lambda w: ray.get_runtime_context().get_node_id(),
        local_env_runner=algo.env_runner_group.num_remote_env_runners() == 0,
    )
    ev = cfg["eval"]
    entry = tasks.get(cfg["env_id"])
    total = int(cfg["total_timesteps"])
    curve, rows = [], []
    t0 = time.time()

    def evaluation(steps, episodes):
        s, m = evaluate(Policy.from_algorithm(algo), cfg, episodes, ev["seed"])
        curve.append(
            {
                "timesteps": int(steps),
                "success_rate": s,
                entry.curve.key: m[entry.curve.key],
                "wall_time": time.time() - t0,
            }
        )
        return s, m

    bar = _progress(total, progress_bar)
    evaluation(0, ev["episodes_during"])
    steps, next_eval = 0, int(ev["every_timesteps"])
    while steps < total:
        r = algo.train()
        er = r["env_runners"]
        new = int(r["num_env_steps_sampled_lifetime"])
        rows.append(
            {
                "iteration": int(r["training_iteration"]),
                "timesteps": new,
                "episode_return_mean": er.get("episode_return_mean", float("nan")),
                "episode_len_mean": er.get("episode_len_mean", float("nan")),
                "iteration_s": float(r["time_this_iter_s"]),
                "wall_time": time.time() - t0,
            }
        )
        if bar is not None:
            bar.update(new - steps)
            bar.set_postfix(ret=f"{rows[-1]['episode_return_mean']:.2f}", len=f"{rows[-1]['episode_len_mean']:.1f}")
        elif progress_bar:
            print(
                f"iteration {rows[-1]['iteration']}: {new} env steps, episode return "
                f"{rows[-1]['episode_return_mean']:.2f}, length {rows[-1]['episode_len_mean']:.1f}",
                flush=True,
            )
        steps = new
        if steps >= next_eval and steps < total:
            next_eval += int(ev["every_timesteps"])
            evaluation(steps, ev["episodes_during"])
    if bar is not None:
        bar.close()
    wall = time.time() - t0
    s, metrics = evaluation(steps, ev["episodes_final"])
    curve[-1]["wall_time"] = wall
    algo.save_to_path(os.path.abspath(os.path.join(run_dir, "checkpoint")))
    _write_csv(os.path.join(run_dir, "eval.csv"), curve)
    _write_csv(os.path.join(run_dir, "progress.csv"), rows)
    env = cfg.get("env", {}) or {}
    plot_curve(
        curve,
        os.path.join(run_dir, "learning_curve.png"),
        f"{entry.env_name}, {env.get('hand')}, {env.get('control')}, RLlib",
        cfg["env_id"],
    )
    return write_summary(
        run_dir,
        cfg,
        s,
        metrics,
        steps,
        wall,
        backend="rllib",
        num_env_runners=settings["env_runners"]["num_env_runners"],
        num_envs_per_env_runner=settings["env_runners"]["num_envs_per_env_runner"],
        ray_nodes=len([n for n in ray.nodes() if n["Alive"]]),
        env_runner_nodes=len(set(runner_nodes)),
        checkpoint="checkpoint",
    )


def _write_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


register_envs()

__all__ = [
    "make_env",
    "RunnerSeeds",
    "register_envs",
    "rllib_settings",
    "ppo_config",
    "train",
    "Policy",
    "load_policy",
    "evaluate",
    "AUTORESET_MODE",
    "PPO_KEYS",
    "RLLIB_SECTIONS",
]
