"""The one evaluator: a policy on a fixed list of held-out seeds, one episode per seed, each
run to its own end.

Every figure of the project that says how well a policy does comes from
:func:`evaluate_policy`: the trainer's learning curves and its final figure (both
backends), the benchmark's table and ``deltahands evaluate``. Episode ``k`` starts from
seed ``seed + k``; the envs run in batches (env ``i`` of a batch is seeded ``first + i``),
and an env whose episode has ended keeps stepping only to keep the batch together: its
later episodes are not counted. So the result depends on the policy and the seeds, not on
the batch size, the number of training envs or the thread count (the envs are
deterministic whatever the threads). Counting the first episodes to finish instead would
over-count the fast ones: on tasks whose successes end early, the successes.

One caveat: a neural policy evaluated in batches of different sizes may differ in the last
bits of a float (BLAS), which can flip an episode on a knife edge; the test of this module
uses a policy and env whose outcome per seed is known exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import ArgumentError

#: The seeds of the held-out episodes, unless a config says otherwise (the trainer's
#: ``eval.seed``, ``deltahands evaluate --seed``): training and demonstrations use others.
HELD_OUT_SEED = 1_000_000


@dataclass
class Evaluation:
    """The outcome of every held-out episode, in seed order, and what they add up to."""

    seeds: list[int]
    successes: list[bool]
    returns: list[float]
    lengths: list[int]
    #: The final info of each episode (the task's metrics read these).
    finals: list[dict]
    #: Per boolean info key (besides is_success and physics_error): whether it was true at
    #: some step of each episode (for the cloth, `pinched` gives the pinch rate).
    ever: dict[str, list[bool]] = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)

    @property
    def episodes(self) -> int:
        return len(self.seeds)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes))

    @property
    def curve_value(self) -> float:
        """The task's learning-curve metric (the first key of its metrics)."""
        return next(iter(self.metrics.values()))

    @property
    def physics_errors(self) -> int:
        return int(sum(bool(f.get("physics_error")) for f in self.finals))


def _check_count(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ArgumentError(f"argument `{name}`: expected an integer >= 1, got {v!r}")
    return int(v)


def evaluate_policy(
    act: Callable[[np.ndarray], np.ndarray],
    make_env: Callable[[int, int], object],
    episodes: int,
    seed: int = HELD_OUT_SEED,
    batch: int = 64,
    metrics: Callable[[list[dict]], dict] | None = None,
) -> Evaluation:
    """Run `act(obs (n, d)) -> actions (n, k)` for one episode on each of the seeds `seed`,
    ..., `seed + episodes - 1`. `make_env(num_envs, first_seed)` returns an SB3-style
    `VecEnv` whose env `i` starts from seed `first_seed + i` (`deltahands.sb3.make_vec_env`);
    at most `batch` envs run at once. `metrics(final infos)` gives the task's metrics."""
    episodes, batch = _check_count("episodes", episodes), _check_count("batch", batch)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ArgumentError(f"argument `seed`: expected an integer >= 0, got {seed!r}")
    out = Evaluation(seeds=[], successes=[], returns=[], lengths=[], finals=[])
    done = 0
    while done < episodes:
        n = min(batch, episodes - done)
        first = int(seed) + done
        venv = make_env(n, first)
        try:
            _run_batch(venv, act, n, first, out)
        finally:
            venv.close()
        done += n
    if metrics is not None:
        out.metrics = metrics(out.finals)
    return out


def _run_batch(venv, act, n: int, first: int, out: Evaluation) -> None:
    """Step one batch until every env's first episode has ended; append those episodes."""
    obs = venv.reset()
    alive = np.ones(n, bool)
    ret, length = np.zeros(n), np.zeros(n, int)
    finals: list[dict | None] = [None] * n
    flags: list[str] | None = None
    ever = None
    while alive.any():
        obs, rew, dones, infos = venv.step(act(obs))
        ret += np.where(alive, rew, 0.0)
        length += alive
        if flags is None:
            flags = _flag_keys(infos[0])
            ever = np.zeros((n, len(flags)), bool)
        for i in np.flatnonzero(alive):
            info = infos[i]
            for j, k in enumerate(flags):
                ever[i, j] |= bool(info.get(k, False))
            if dones[i]:
                finals[i] = {k: v for k, v in info.items() if k != "terminal_observation"}
                alive[i] = False
    for i in range(n):
        out.seeds.append(first + i)
        out.successes.append(bool(finals[i]["is_success"]))
        out.returns.append(float(ret[i]))
        out.lengths.append(int(length[i]))
        out.finals.append(finals[i])
        for j, k in enumerate(flags):
            out.ever.setdefault(k, []).append(bool(ever[i, j]))


def _flag_keys(info: dict) -> list[str]:
    return [k for k, v in info.items() if isinstance(v, (bool, np.bool_)) and k not in ("is_success", "physics_error")]


def task_env_factory(cfg: dict, **overrides):
    """`make_env(num_envs, first_seed)` for the env of a training config (its `env_id` and
    `env` arguments), through the SB3 adapter."""
    from ..sb3 import make_vec_env

    env = {**(cfg.get("env", {}) or {}), **overrides}
    return lambda n, first: make_vec_env(cfg["env_id"], num_envs=n, seed=first, **env)


def evaluate_config(act, cfg: dict, episodes: int, seed: int, batch: int | None = None) -> Evaluation:
    """:func:`evaluate_policy` on the env of a training config, with its task's metrics;
    batches of the config's `num_envs` envs unless `batch` says otherwise."""
    from .. import tasks

    entry = tasks.get(cfg["env_id"])
    n = int(batch or cfg.get("num_envs", 64))
    return evaluate_policy(act, task_env_factory(cfg), episodes, seed, batch=n, metrics=entry.metrics)


def model_actor(model, norm=None, deterministic: bool = True):
    """`act(obs) -> actions` of an SB3 model, its observations normalised by a VecNormalize's
    statistics when given (without updating them)."""

    def act(obs):
        o = norm.normalize_obs(obs) if norm is not None else obs
        return model.predict(o, deterministic=deterministic)[0]

    return act
