"""The training config's schema: reading a YAML file and checking every field, so that a
typo or a bad value is a ``ConfigError`` naming its dotted field (``ppo.n_steps: ...``)
before anything runs, and a YAML syntax error names its line and column.

The sections (``deltahands/configs/*.yaml`` are complete examples):

- ``env_id``: a registered DeltaHands id (or a task's short name, ``cube``);
- ``env``: the env's own arguments, checked by the env when it is made;
- ``num_envs``: an integer >= 1; ``total_timesteps``, ``seed``: integers >= 0 (0 steps: only
  the aids' pretraining, then the evaluation);
- ``normalize``: VecNormalize's ``obs``, ``reward`` (booleans), ``clip_obs`` (> 0);
- ``ppo``: keyword arguments of stable-baselines3's ``PPO`` (its signature lists the names);
  the common ones are range-checked;
- ``eval``: ``every_timesteps``, ``episodes_during``, ``episodes_final`` (>= 1), ``seed``;
- ``checkpoint``: ``every_timesteps`` (>= 1, default 200000);
- ``aids``: the training aids (``deltahands.training.aids.DEFAULTS`` lists their keys);
- ``rllib``: extra RLlib ``PPOConfig`` sections (``deltahands.training.rllib``).
"""

from __future__ import annotations

import numbers

import yaml

from .. import tasks
from ..errors import ConfigError

TOP = (
    "env_id",
    "env",
    "num_envs",
    "total_timesteps",
    "seed",
    "normalize",
    "ppo",
    "eval",
    "checkpoint",
    "aids",
    "rllib",
)
REQUIRED = ("env_id", "env", "num_envs", "total_timesteps", "seed", "ppo", "eval")
NORMALIZE = ("obs", "reward", "clip_obs")
EVAL = ("every_timesteps", "episodes_during", "episodes_final", "seed")
CHECKPOINT = ("every_timesteps", "every_seconds")
#: Upper bounds of the counts (a typo must not allocate the machine away): num_envs as the
#: envs' own bound, the rest far above any run of this project.
MAX_TIMESTEPS = 10**10
MAX_EVAL_EPISODES = 100_000
#: policy_kwargs the trainer passes to SB3's MlpPolicy, and the activations it maps by name.
POLICY_KWARGS = ("net_arch", "log_std_init", "activation_fn", "ortho_init")
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}

#: The one table of defaults of the optional training-config fields, read by both backends
#: (SB3 and RLlib) through :func:`setting`; a shipped config may still set every one.
DEFAULTS = {
    "normalize": {"obs": True, "reward": True, "clip_obs": 10.0},
    # Both: a kill loses at most 200k env steps or 5 minutes of training.
    "checkpoint": {"every_timesteps": 200_000, "every_seconds": 300},
    # SB3 PPO's own defaults, stated once so that the RLlib mapping uses the same.
    "ppo": {"gamma": 0.99, "learning_rate": 3e-4, "batch_size": 64, "policy_kwargs": {"net_arch": [64, 64]}},
}


def setting(cfg: dict, key: str):
    """The value of dotted field `key` of a training config, or its default (`DEFAULTS`)."""
    node, default = cfg, DEFAULTS
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
        default = default[part]
    return default if node is None else node


#: The largest YAML text read (a config, a suite, a run's config.yaml); a training config is
#: about 2 kB.
MAX_YAML_BYTES = 1 << 20


#: The most values a config may hold once its aliases are expanded (a training config has a
#: few hundred): a small file of nested aliases ("billion laughs") expands exponentially.
MAX_YAML_VALUES = 100_000


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader (no tags that build objects) that also refuses a mapping with a
    key given twice, which YAML would silently resolve to the last value. Anchors and
    aliases stay allowed (the smoke suite shares its PPO settings so), but `parse_yaml`
    bounds what they expand to."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *shared`, merged by YAML itself
                continue
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, (str, int, float, bool)) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} is given twice in one mapping", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str, where: str):
    """YAML text as Python objects, strictly (`_StrictLoader`: no object tags, no duplicate
    keys; at most `MAX_YAML_BYTES`, and at most `MAX_YAML_VALUES` once aliases are expanded);
    any problem is a ConfigError with its line and column."""
    if not isinstance(text, str):
        raise ConfigError(f"{where}: expected YAML text, got {type(text).__name__}")
    if len(text.encode("utf-8", "replace")) > MAX_YAML_BYTES:
        raise ConfigError(f"{where}: the YAML is over {MAX_YAML_BYTES >> 10} kB; a training config is a few kB")
    try:
        out = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        raise ConfigError(f"{where}: invalid YAML at {at}{e.problem or e.context}") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{where}: invalid YAML: {e}") from None
    except RecursionError:
        raise ConfigError(f"{where}: the YAML nests too deeply") from None
    if _expanded_size(out) > MAX_YAML_VALUES:
        raise ConfigError(
            f"{where}: the YAML expands to over {MAX_YAML_VALUES:,} values (nested anchors and aliases); "
            "a config has a few hundred"
        )
    return out


def _expanded_size(obj) -> int:
    """How many values `obj` holds when every shared (aliased) part is counted each time it
    is used, in time proportional to its distinct parts."""
    memo: dict[int, int] = {}

    def size(o) -> int:
        if not isinstance(o, (dict, list)):
            return 1
        k = id(o)
        if k not in memo:
            memo[k] = 0  # a cycle (a recursive alias) counts once
            items = list(o.keys()) + list(o.values()) if isinstance(o, dict) else o
            memo[k] = 1 + sum(size(x) for x in items)
            memo[k] = min(memo[k], MAX_YAML_VALUES + 1)
        return memo[k]

    try:
        return size(obj)
    except RecursionError:
        return MAX_YAML_VALUES + 1


def read_yaml_file(path: str, what: str = "config"):
    """A YAML file a user hands over: a regular file of at most `MAX_YAML_BYTES`, parsed
    strictly (`parse_yaml`); the error names the argument, never the file's contents."""
    import os
    import stat

    try:
        st = os.stat(path)
    except OSError as e:
        raise ConfigError(f"{what} {path!r}: cannot be read ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{what} {path!r}: not a regular file")
    if st.st_size > MAX_YAML_BYTES:
        raise ConfigError(f"{what} {path!r}: {st.st_size} bytes, over the {MAX_YAML_BYTES >> 10} kB a config may have")
    with open(path, "rb") as f:
        data = f.read(MAX_YAML_BYTES + 1)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path!r}: not UTF-8 text") from None
    return parse_yaml(text, f"{what} {path!r}")


def _int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _num(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and v == v and abs(v) != float("inf")


def _ppo_arguments() -> tuple[str, ...] | None:
    """SB3 PPO's keyword arguments, or None without stable-baselines3 (the RLlib backend
    maps the common ones itself)."""
    import inspect

    try:
        from stable_baselines3 import PPO
    except ImportError:
        return None

    # `policy`, `env`, `seed` and `device` are the trainer's own.
    skip = {"self", "policy", "env", "seed", "device", "_init_setup_model"}
    return tuple(p for p in inspect.signature(PPO.__init__).parameters if p not in skip)


# name -> (check, what it must be)
PPO_RANGES = {
    "n_steps": (lambda v: _int(v) and 1 <= v <= 100_000, "an integer in [1, 100000]"),
    "batch_size": (lambda v: _int(v) and 1 <= v <= 10**7, "an integer in [1, 10000000]"),
    "n_epochs": (lambda v: _int(v) and 1 <= v <= 1000, "an integer in [1, 1000]"),
    "learning_rate": (lambda v: _num(v) and v > 0, "a number > 0"),
    "gamma": (lambda v: _num(v) and 0 < v <= 1, "a number in (0, 1]"),
    "gae_lambda": (lambda v: _num(v) and 0 <= v <= 1, "a number in [0, 1]"),
    "clip_range": (lambda v: _num(v) and v > 0, "a number > 0"),
    "ent_coef": (lambda v: _num(v) and v >= 0, "a number >= 0"),
    "vf_coef": (lambda v: _num(v) and v >= 0, "a number >= 0"),
    "max_grad_norm": (lambda v: _num(v) and v > 0, "a number > 0"),
    "policy_kwargs": (lambda v: isinstance(v, dict), "a mapping"),
}


def _layers(v) -> bool:
    return isinstance(v, list) and 1 <= len(v) <= 8 and all(_int(h) and 1 <= h <= 4096 for h in v)


def _policy_kwargs(pk: dict, problems: list[str]) -> None:
    for k in pk:
        if k not in POLICY_KWARGS:
            problems.append(f"ppo.policy_kwargs.{k}: unknown key; allowed: {', '.join(POLICY_KWARGS)}")
    arch = pk.get("net_arch")
    if arch is not None and not (
        _layers(arch) or (isinstance(arch, dict) and set(arch) == {"pi", "vf"} and all(map(_layers, arch.values())))
    ):
        problems.append(
            "ppo.policy_kwargs.net_arch: expected 1 to 8 layer widths in [1, 4096], or {pi: [...], vf: [...]}, "
            f"got {arch!r}"
        )
    if "log_std_init" in pk and not (_num(pk["log_std_init"]) and -20 <= pk["log_std_init"] <= 2):
        problems.append(f"ppo.policy_kwargs.log_std_init: expected a number in [-20, 2], got {pk['log_std_init']!r}")
    if "activation_fn" in pk and pk["activation_fn"] not in ACTIVATIONS:
        problems.append(
            f"ppo.policy_kwargs.activation_fn: allowed {', '.join(ACTIVATIONS)}, got {pk['activation_fn']!r}"
        )
    if "ortho_init" in pk and not isinstance(pk["ortho_init"], bool):
        problems.append(f"ppo.policy_kwargs.ortho_init: expected true or false, got {pk['ortho_init']!r}")


def sb3_ppo_kwargs(cfg: dict) -> dict:
    """The config's `ppo` section as SB3's PPO takes it (an activation's name as its torch class)."""
    import copy

    import torch

    ppo = copy.deepcopy(cfg["ppo"])
    pk = ppo.get("policy_kwargs")
    if isinstance(pk, dict) and isinstance(pk.get("activation_fn"), str):
        pk["activation_fn"] = getattr(torch.nn, ACTIVATIONS[pk["activation_fn"]])
    return ppo


def _section(cfg: dict, name: str, keys, problems: list[str]) -> dict:
    v = cfg.get(name)
    if v is None:
        return {}
    if not isinstance(v, dict):
        problems.append(f"{name}: expected a mapping, got {v!r}")
        return {}
    for k in v:
        if k not in keys:
            problems.append(f"{name}.{k}: unknown key; allowed: {', '.join(keys)}")
    return v


def check(cfg, where: str = "config") -> dict:
    """Raise ConfigError listing every problem of a training config (each naming its dotted
    field); return the config unchanged when it has none."""
    from . import aids

    if not isinstance(cfg, dict):
        raise ConfigError(f"{where}: expected a mapping of {', '.join(TOP)}, got {cfg!r}")
    problems: list[str] = []
    for k in cfg:
        if k not in TOP:
            problems.append(f"{k}: unknown key; allowed: {', '.join(TOP)}")
    for k in REQUIRED:
        if k not in cfg:
            problems.append(f"{k}: missing")
    if "env_id" in cfg:
        if not isinstance(cfg["env_id"], str):
            problems.append(
                f"env_id: expected a registered id, got {cfg['env_id']!r}; allowed: "
                f"{', '.join(e.id for e in tasks.entries())}"
            )
        else:
            try:
                tasks.get(cfg["env_id"])
            except ConfigError as e:  # UnknownNameError, listing the ids
                problems.append(f"env_id: {e}")
    if "env" in cfg:
        if not isinstance(cfg["env"], dict):
            problems.append(f"env: expected a mapping of env arguments, got {cfg['env']!r}")
        else:
            # The trainer names runs by them; the env checks their values when it is made.
            for k in ("hand", "control"):
                if not isinstance(cfg["env"].get(k), str):
                    problems.append(f"env.{k}: expected a name, got {cfg['env'].get(k)!r}")
    # total_timesteps 0: no PPO update, only what the aids train first (BC), then the evaluation.
    from ..envs._common import MAX_ENVS

    for k, lo, hi in (("num_envs", 1, MAX_ENVS), ("total_timesteps", 0, MAX_TIMESTEPS), ("seed", 0, 2**63 - 1)):
        if k in cfg and not (_int(cfg[k]) and lo <= cfg[k] <= hi):
            problems.append(f"{k}: expected an integer in [{lo}, {hi}], got {cfg[k]!r}")
    n = _section(cfg, "normalize", NORMALIZE, problems)
    for k in ("obs", "reward"):
        if k in n and not isinstance(n[k], bool):
            problems.append(f"normalize.{k}: expected true or false, got {n[k]!r}")
    if "clip_obs" in n and not (_num(n["clip_obs"]) and n["clip_obs"] > 0):
        problems.append(f"normalize.clip_obs: expected a number > 0, got {n['clip_obs']!r}")
    names = _ppo_arguments()
    ppo = _section(
        cfg,
        "ppo",
        names if names is not None else tuple(cfg["ppo"] if isinstance(cfg.get("ppo"), dict) else ()),
        problems,
    )
    for k, v in ppo.items():
        if k in PPO_RANGES and not PPO_RANGES[k][0](v):
            problems.append(f"ppo.{k}: expected {PPO_RANGES[k][1]}, got {v!r}")
    if isinstance(ppo.get("policy_kwargs"), dict):
        _policy_kwargs(ppo["policy_kwargs"], problems)
    ev = _section(cfg, "eval", EVAL, problems)
    for k in EVAL:
        lo, hi = (0, 2**63 - 1) if k == "seed" else (1, MAX_TIMESTEPS if k == "every_timesteps" else MAX_EVAL_EPISODES)
        if k in ev and not (_int(ev[k]) and lo <= ev[k] <= hi):
            problems.append(f"eval.{k}: expected an integer in [{lo}, {hi}], got {ev[k]!r}")
    for k in EVAL[:3]:
        if "eval" in cfg and isinstance(cfg["eval"], dict) and k not in ev:
            problems.append(f"eval.{k}: missing")
    ck = _section(cfg, "checkpoint", CHECKPOINT, problems)
    if "every_timesteps" in ck and not (_int(ck["every_timesteps"]) and ck["every_timesteps"] >= 1):
        problems.append(f"checkpoint.every_timesteps: expected an integer >= 1, got {ck['every_timesteps']!r}")
    if "every_seconds" in ck and not (_num(ck["every_seconds"]) and ck["every_seconds"] > 0):
        problems.append(f"checkpoint.every_seconds: expected a number of seconds > 0, got {ck['every_seconds']!r}")
    if "rllib" in cfg and cfg["rllib"] is not None and not isinstance(cfg["rllib"], dict):
        problems.append(f"rllib: expected a mapping of PPOConfig sections, got {cfg['rllib']!r}")
    if "aids" in cfg:
        try:
            aids.check(cfg)
        except ConfigError as e:
            problems.append(str(e))
    if problems:
        raise ConfigError(f"{where}: " + "; ".join(problems))
    return cfg
