"""A trained SB3 policy as files that load no code: the run directory's pickle-free format.

A run directory of ``deltahands train`` (and every benchmark run) holds, besides SB3's own
``model.zip`` (an export for SB3 users; it contains pickles):

- ``policy.safetensors``: the actor's weights (the policy MLP, the action head and the
  log standard deviation), float32, in the safetensors format (a JSON header and raw
  arrays: nothing in it is executed);
- ``policy.json``: the format version, the layer sizes and activation, the observation and
  action sizes, the SHA-256 of ``policy.safetensors`` and the normalisation: the
  observation statistics of VecNormalize (mean, variance, count), its epsilon and clip.

No optimiser state and no value network are kept: they are for continuing a training, which
``--resume`` does from ``checkpoint/``. :func:`load_actor` rebuilds the deterministic
policy with the same torch operations as SB3's ``predict`` (flatten, MLP, mean, clip to the
action box) and VecNormalize's observation formula, so it acts bit for bit as the model it
was written from (`tests/test_policy_files.py`). Every value read is validated: sizes are
bounded, arrays have the shapes the header says, numbers are finite.
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np

from ..errors import ArgumentError

FORMAT = "deltahands-policy"
VERSION = 1
WEIGHTS, META = "policy.safetensors", "policy.json"
#: Bounds of what a policy file may describe (a file from someone else is validated before
#: anything is allocated).
MAX_LAYERS, MAX_WIDTH, MAX_DIM = 8, 4096, 100_000
MAX_WEIGHTS_BYTES = 512 * 2**20
ACTIVATIONS = ("tanh", "relu")


def save_policy(run_dir: str, model, norm) -> dict:
    """Write the actor of SB3 PPO `model` and the observation statistics of VecNormalize
    `norm` (None: no normalisation) into `run_dir`; returns the metadata written."""
    import torch
    from safetensors.torch import save_file

    policy = model.policy
    layers = [m for m in policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    acts = {type(m).__name__.lower() for m in policy.mlp_extractor.policy_net if not isinstance(m, torch.nn.Linear)}
    if len(acts) > 1 or not acts <= {"tanh", "relu"}:
        raise ArgumentError(
            f"argument `model`: its policy network's activations {sorted(acts)} are not one of {ACTIVATIONS}"
        )
    tensors = {}
    for i, m in enumerate(layers):
        tensors[f"pi.{i}.weight"] = m.weight.detach().cpu().contiguous()
        tensors[f"pi.{i}.bias"] = m.bias.detach().cpu().contiguous()
    tensors["action.weight"] = policy.action_net.weight.detach().cpu().contiguous()
    tensors["action.bias"] = policy.action_net.bias.detach().cpu().contiguous()
    tensors["log_std"] = policy.log_std.detach().cpu().contiguous()
    path = os.path.join(run_dir, WEIGHTS)
    tmp = path + ".tmp"
    save_file(tensors, tmp)
    os.replace(tmp, path)
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "obs_dim": int(policy.observation_space.shape[0]),
        "act_dim": int(policy.action_space.shape[0]),
        "hidden": [int(m.out_features) for m in layers],
        "activation": acts.pop() if acts else "tanh",
        "weights_sha256": sha256_file(path),
        "normalize": None,
    }
    if norm is not None and norm.norm_obs:
        meta["normalize"] = {
            "mean": [float(x) for x in norm.obs_rms.mean],
            "var": [float(x) for x in norm.obs_rms.var],
            "count": float(norm.obs_rms.count),
            "epsilon": float(norm.epsilon),
            "clip_obs": float(norm.clip_obs),
        }
    with open(os.path.join(run_dir, META + ".tmp"), "w") as f:
        json.dump(meta, f)
    os.replace(os.path.join(run_dir, META + ".tmp"), os.path.join(run_dir, META))
    return meta


def has_policy(run_dir: str) -> bool:
    return os.path.isfile(os.path.join(run_dir, META)) and os.path.isfile(os.path.join(run_dir, WEIGHTS))


def sha256_file(path: str) -> str:
    """The SHA-256 of a file, read in 1 MB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _bad(run_dir: str, what: str) -> ArgumentError:
    return ArgumentError(f"argument `run_dir`: {run_dir!r}: {what}")


def _read_meta(run_dir: str) -> dict:
    path = os.path.join(run_dir, META)
    if not os.path.isfile(path) or os.path.getsize(path) > 16 * 2**20:
        raise _bad(run_dir, f"{META} is missing, not a regular file or over 16 MB")
    try:
        with open(path) as f:
            meta = json.load(f)
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise _bad(run_dir, f"{META} is not valid JSON ({type(e).__name__})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise _bad(run_dir, f"{META} is not a {FORMAT} file of version {VERSION}")

    def count(v, lo, hi):
        return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi

    hidden = meta.get("hidden")
    ok = (
        count(meta.get("obs_dim"), 1, MAX_DIM)
        and count(meta.get("act_dim"), 1, MAX_DIM)
        and isinstance(hidden, list)
        and 1 <= len(hidden) <= MAX_LAYERS
        and all(count(h, 1, MAX_WIDTH) for h in hidden)
        and meta.get("activation") in ACTIVATIONS
        and isinstance(meta.get("weights_sha256"), str)
    )
    if not ok:
        raise _bad(
            run_dir,
            f"{META}: obs_dim and act_dim must be integers in [1, {MAX_DIM}], hidden 1 to {MAX_LAYERS} widths in "
            f"[1, {MAX_WIDTH}], activation one of {', '.join(ACTIVATIONS)}",
        )
    nrm = meta.get("normalize")
    if nrm is not None:
        d = meta["obs_dim"]
        vecs = [np.asarray(nrm.get(k), dtype=np.float64) if isinstance(nrm, dict) else None for k in ("mean", "var")]
        scalars = [nrm.get(k) if isinstance(nrm, dict) else None for k in ("count", "epsilon", "clip_obs")]
        if not all(v is not None and v.shape == (d,) and np.isfinite(v).all() for v in vecs) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in scalars
        ):
            raise _bad(
                run_dir,
                f"{META}: normalize needs finite mean and var of length {d} and finite count, epsilon, clip_obs",
            )
        if (vecs[1] < 0).any() or scalars[1] <= 0 or scalars[2] <= 0:
            raise _bad(run_dir, f"{META}: normalize: var must be >= 0, epsilon and clip_obs > 0")
    return meta


def load_actor(run_dir: str, deterministic: bool = True):
    """`act(obs (n, d)) -> actions (n, k)` of the policy files in `run_dir`; loads no code."""
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    meta = _read_meta(run_dir)
    path = os.path.join(run_dir, WEIGHTS)
    if not os.path.isfile(path) or os.path.getsize(path) > MAX_WEIGHTS_BYTES:
        raise _bad(run_dir, f"{WEIGHTS} is missing, not a regular file or over {MAX_WEIGHTS_BYTES >> 20} MB")
    if sha256_file(path) != meta["weights_sha256"]:
        raise _bad(run_dir, f"{WEIGHTS} does not match the SHA-256 in {META} (a torn or changed file)")
    try:
        t = load_file(path)
    except (SafetensorError, OSError, ValueError) as e:
        raise _bad(run_dir, f"{WEIGHTS} is not a valid safetensors file ({type(e).__name__})") from None
    sizes = [meta["obs_dim"], *meta["hidden"]]
    want = {f"pi.{i}.weight": (sizes[i + 1], sizes[i]) for i in range(len(meta["hidden"]))}
    want.update({f"pi.{i}.bias": (sizes[i + 1],) for i in range(len(meta["hidden"]))})
    want.update(
        {
            "action.weight": (meta["act_dim"], sizes[-1]),
            "action.bias": (meta["act_dim"],),
            "log_std": (meta["act_dim"],),
        }
    )
    if set(t) != set(want) or any(tuple(t[k].shape) != s or t[k].dtype != torch.float32 for k, s in want.items()):
        raise _bad(run_dir, f"{WEIGHTS}: expected float32 tensors {want}")
    if not all(bool(torch.isfinite(v).all()) for v in t.values()):
        raise _bad(run_dir, f"{WEIGHTS}: non-finite weights")
    act_fn = torch.nn.Tanh if meta["activation"] == "tanh" else torch.nn.ReLU
    mods = []
    for i in range(len(meta["hidden"])):
        lin = torch.nn.Linear(sizes[i], sizes[i + 1])
        lin.weight.data, lin.bias.data = t[f"pi.{i}.weight"], t[f"pi.{i}.bias"]
        mods += [lin, act_fn()]
    pi = torch.nn.Sequential(*mods)
    head = torch.nn.Linear(sizes[-1], meta["act_dim"])
    head.weight.data, head.bias.data = t["action.weight"], t["action.bias"]
    std = torch.exp(t["log_std"])
    nrm = meta["normalize"]
    mean = var = None
    if nrm is not None:
        mean, var = np.asarray(nrm["mean"], np.float64), np.asarray(nrm["var"], np.float64)

    def act(obs):
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] != meta["obs_dim"]:
            raise ArgumentError(f"argument `obs`: expected shape (n, {meta['obs_dim']}), got {list(obs.shape)}")
        if nrm is not None:
            # VecNormalize's own formula (stable_baselines3.common.vec_env.VecNormalize).
            obs = np.clip((obs - mean) / np.sqrt(var + nrm["epsilon"]), -nrm["clip_obs"], nrm["clip_obs"])
            obs = obs.astype(np.float32)
        with torch.no_grad():
            x = torch.as_tensor(obs).float()
            m = head(pi(x))
            a = m if deterministic else torch.distributions.Normal(m, std.expand_as(m)).sample()
        return np.clip(a.numpy(), -1.0, 1.0)

    return act
