"""Training checkpoints that are atomic, verified and load no code.

A checkpoint is one folder ``RUN_DIR/checkpoint/step-N/``:

- ``policy.safetensors``: the whole policy's weights (actor and critic);
- ``optimizer.safetensors`` and, in ``state.json``, the optimiser's hyperparameters: Adam's
  moments and step counts;
- ``arrays.safetensors``: VecNormalize's statistics, the last observations, the torch and
  numpy generators' states and every training env's state (its bytes);
- ``state.json``: step counts, the curve so far, the schedule of evaluations and
  checkpoints, the aids' report and the curriculum's generator;
- ``manifest.json``, written last: the step and the SHA-256 of every other file.

It is written into ``checkpoint/.tmp-step-N/`` with every file fsynced, then renamed into
place (a rename is atomic), then ``checkpoint/latest.json`` names it (written the same
way), then all but the two newest checkpoints are removed. A kill at any moment leaves the
previous checkpoint whole and named. A full disk (or any write error) removes the temporary folder
and raises :class:`CheckpointError` naming the last complete checkpoint. Reading verifies
the manifest's hashes and refuses a torn or truncated checkpoint, naming the file and the
last good step; nothing read is unpickled (safetensors and JSON only).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil

import numpy as np

from ..errors import DeltaHandsError
from .policy_files import sha256_file

FORMAT, VERSION = "deltahands-checkpoint", 1
LATEST = "latest.json"
FILES = ("policy.safetensors", "optimizer.safetensors", "arrays.safetensors", "state.json")
#: Bounds of what a checkpoint may hold, checked before reading a file.
MAX_FILE_BYTES = 2 << 30


class CheckpointError(DeltaHandsError):
    """A checkpoint could not be written, or is torn, truncated or not one."""


def _fsync_write(path: str, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def latest_step(ckpt_dir: str) -> int | None:
    """The step of the checkpoint `latest.json` names, or None (no checkpoint yet)."""
    try:
        with open(os.path.join(ckpt_dir, LATEST)) as f:
            d = json.load(f)
        return int(d["step"]) if isinstance(d, dict) and isinstance(d.get("step"), int) else None
    except (OSError, ValueError):
        return None


def exists(ckpt_dir: str) -> bool:
    return latest_step(ckpt_dir) is not None


def save(ckpt_dir: str, step: int, tensors: dict, arrays: dict, state: dict) -> str:
    """Write one checkpoint atomically (module docstring); return its folder."""
    from safetensors.numpy import save as save_numpy
    from safetensors.torch import save as save_torch

    os.makedirs(ckpt_dir, exist_ok=True)
    name = f"step-{int(step)}"
    tmp = os.path.join(ckpt_dir, f".tmp-{name}")
    final = os.path.join(ckpt_dir, name)
    before = latest_step(ckpt_dir)
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        blobs = {
            "policy.safetensors": save_torch(tensors["policy"]),
            "optimizer.safetensors": save_torch(tensors["optimizer"]) if tensors["optimizer"] else save_torch({}),
            "arrays.safetensors": save_numpy({k: np.ascontiguousarray(v) for k, v in arrays.items()}),
            "state.json": json.dumps(state, default=_plain).encode(),
        }
        for fname, data in blobs.items():
            _fsync_write(os.path.join(tmp, fname), data)
        manifest = {"format": FORMAT, "version": VERSION, "step": int(step)}
        manifest["files"] = {f: hashlib.sha256(b).hexdigest() for f, b in blobs.items()}
        _fsync_write(os.path.join(tmp, "manifest.json"), json.dumps(manifest).encode())
        _fsync_dir(tmp)
        if os.path.exists(final):
            shutil.rmtree(final)
        os.replace(tmp, final)
        _fsync_write(os.path.join(ckpt_dir, LATEST + ".tmp"), json.dumps({"step": int(step), "path": name}).encode())
        os.replace(os.path.join(ckpt_dir, LATEST + ".tmp"), os.path.join(ckpt_dir, LATEST))
        _fsync_dir(ckpt_dir)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        last = "none" if before is None else f"step {before} ({os.path.join(ckpt_dir, f'step-{before}')})"
        raise CheckpointError(
            f"cannot write the checkpoint at step {step} into {ckpt_dir!r}: {e.strerror or e} (nothing of it is left); "
            f"the last complete checkpoint is {last}"
        ) from None
    # Keep this one and the one before (the last good step, should this one ever be torn).
    keep = {name} | ({f"step-{before}"} if before is not None and before != step else set())
    for other in os.listdir(ckpt_dir):
        if other not in keep and (other.startswith("step-") or other.startswith(".tmp-")):
            shutil.rmtree(os.path.join(ckpt_dir, other), ignore_errors=True)
    return final


def _plain(v):
    """numpy scalars and arrays in the state as JSON numbers and lists."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


def steps(ckpt_dir: str) -> list[int]:
    """The steps of the checkpoint folders present, newest first."""
    out = []
    for name in os.listdir(ckpt_dir) if os.path.isdir(ckpt_dir) else ():
        if name.startswith("step-") and name[5:].isdigit():
            out.append(int(name[5:]))
    return sorted(out, reverse=True)


def verify(ckpt_dir: str, step: int) -> str | None:
    """None when the checkpoint of `step` is complete, else what is wrong with it."""
    folder = os.path.join(ckpt_dir, f"step-{step}")
    try:
        with open(os.path.join(folder, "manifest.json")) as f:
            manifest = json.load(f)
    except (OSError, ValueError):
        return f"{os.path.join(folder, 'manifest.json')} is missing or not JSON"
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or manifest.get("step") != step:
        return f"{os.path.join(folder, 'manifest.json')} is not a {FORMAT} manifest of step {step}"
    files = manifest.get("files")
    if not isinstance(files, dict) or set(files) != set(FILES):
        return f"the manifest lists {sorted(files) if isinstance(files, dict) else files}, not {list(FILES)}"
    for fname, digest in files.items():
        path = os.path.join(folder, fname)
        if not os.path.isfile(path) or os.path.getsize(path) > MAX_FILE_BYTES:
            return f"{path} is missing or over {MAX_FILE_BYTES >> 30} GB"
        if sha256_file(path) != digest:
            return f"{path} does not match its SHA-256 in the manifest (torn or truncated)"
    return None


def load(ckpt_dir: str, step: int | None = None) -> tuple[dict, dict, dict, int]:
    """A checkpoint, verified (the latest unless `step` says which): (policy and optimiser
    tensors, arrays, state, step). A torn or truncated one is refused, naming the file and
    the last good step."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file as load_numpy
    from safetensors.torch import load_file as load_torch

    if step is None:
        step = latest_step(ckpt_dir)
        if step is None:
            raise CheckpointError(f"{ckpt_dir!r} holds no checkpoint ({LATEST} is missing or unreadable)")
    problem = verify(ckpt_dir, step)
    if problem is not None:
        good = next((s for s in steps(ckpt_dir) if s != step and verify(ckpt_dir, s) is None), None)
        hint = (
            f"the last good checkpoint is step {good}: resume from it with --checkpoint-step {good}"
            if good is not None
            else "there is no other complete checkpoint: start the run again with --force"
        )
        raise CheckpointError(f"the checkpoint at step {step} is torn or truncated: {problem}; {hint}")
    folder = os.path.join(ckpt_dir, f"step-{step}")
    try:
        tensors = {
            "policy": load_torch(os.path.join(folder, "policy.safetensors")),
            "optimizer": load_torch(os.path.join(folder, "optimizer.safetensors")),
        }
        arrays = load_numpy(os.path.join(folder, "arrays.safetensors"))
        with open(os.path.join(folder, "state.json")) as f:
            state = json.load(f)
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"the checkpoint at step {step}: a file does not parse ({type(e).__name__})") from None
    return tensors, arrays, state, step


# --- SB3 and numpy state as tensors, arrays and JSON -------------------------------------


def optimizer_to_files(optimizer) -> tuple[dict, dict]:
    """Adam's state dict as tensors (its moments and step counts) and JSON (its groups)."""
    sd = optimizer.state_dict()
    tensors, scalars = {}, {}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            if hasattr(v, "shape"):
                tensors[f"{pid}.{k}"] = v.detach().cpu().contiguous()
            else:
                scalars[f"{pid}.{k}"] = v
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def optimizer_from_files(tensors: dict, meta: dict) -> dict:
    state: dict = {}
    for key, v in tensors.items():
        pid, k = key.split(".", 1)
        state.setdefault(int(pid), {})[k] = v
    for key, v in meta.get("scalars", {}).items():
        pid, k = key.split(".", 1)
        state.setdefault(int(pid), {})[k] = v
    return {"state": state, "param_groups": meta["param_groups"]}


def numpy_rng_to_files(st) -> tuple[np.ndarray, dict]:
    """`np.random.get_state()` as its key array and JSON."""
    name, keys, pos, has_gauss, cached = st
    return np.asarray(keys, np.uint32), {
        "name": name,
        "pos": int(pos),
        "has_gauss": int(has_gauss),
        "cached": float(cached),
    }


def numpy_rng_from_files(keys: np.ndarray, meta: dict):
    return (meta["name"], keys.astype(np.uint32), meta["pos"], meta["has_gauss"], meta["cached"])
