"""Everything the viewer takes from the trainer, in one module: the run directory's policy
loader and the demonstrations' Minari format (the apps layer may import the trainer;
docs/architecture.md)."""

from __future__ import annotations

# The Minari format of `deltahands datasets record`.
from ..training.demos import DEMO_SEED, _minari, dataset_name, write_dataset  # noqa: F401

# load_actor: a run directory's policy (its pickle-free policy files and config.yaml, or an
# RLlib run); load_config: a task's shipped training config.
from ..training.runs import load_actor  # noqa: F401
from ..training.train import load_config  # noqa: F401


def training_env(task: str) -> dict:
    """The env arguments of `task`'s shipped training config besides hand and control (the
    cube's, cap's, cloth's and cable's are delta mode): what `deltahands train` and
    `deltahands datasets record` run, so demos recorded in the viewer train with them."""
    cfg = load_config(None, {}, task=task)
    return {k: v for k, v in cfg.get("env", {}).items() if k not in ("hand", "control", "num_threads")}
