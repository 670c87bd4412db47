"""What every benchmark run records of where it came from: the git commit (and whether the tree
had uncommitted changes), the package versions and the machine."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata

_LOADED: dict = {}


def git_commit(path: str | None = None) -> dict:
    """The git commit of the repository holding this package (or `path`), and whether the
    working tree had uncommitted changes, as it was when this process first asked: the code a
    running suite executes is what it imported at its start, even if the checkout moves on."""
    here = path or os.path.dirname(os.path.abspath(__file__))
    if here not in _LOADED:
        _LOADED[here] = _git_commit(here)
    return _LOADED[here]


def uncommitted_sources(suite_path: str) -> list[str] | None:
    """The files with uncommitted changes that a run of the suite at `suite_path` depends on
    (the Rust crates, the Python package, the suite and the training configs), when the
    suite is a file tracked by the git checkout holding this package; None when it is not
    (a suite of your own, or an installed package: there is no commit to name)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        root = subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], cwd=here, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        suite = os.path.relpath(os.path.realpath(suite_path), os.path.realpath(root))
        tracked = subprocess.run(
            ["git", "ls-files", "--error-unmatch", suite], cwd=root, capture_output=True, text=True, timeout=10
        )
        if suite.startswith("..") or tracked.returncode != 0:
            return None
        paths = ["crates", "python", suite, "training/configs"]
        out = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", *paths],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return [line[3:] for line in out.splitlines() if line.strip()]


def _git_commit(here: str) -> dict:
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
        return {"commit": commit, "dirty": bool(status.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}


PACKAGES = ["deltahands", "numpy", "scipy", "torch", "stable-baselines3", "gymnasium", "matplotlib", "pyyaml", "tqdm"]


def versions() -> dict:
    out = {"python": platform.python_version()}
    for p in PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = None
    return out


def machine() -> dict:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }


def _action_dim(cfg: dict) -> int:
    import gymnasium as gym

    v = gym.make_vec(
        cfg["env_id"], num_envs=1, vectorization_mode="vector_entry_point", num_threads=1, **cfg.get("env", {})
    )
    n = int(v.single_action_space.shape[0])
    v.close()
    return n
