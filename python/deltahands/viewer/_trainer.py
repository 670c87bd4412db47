"""Everything the viewer takes from the trainer, in one module: the run directory's policy
loader and the demonstrations' Minari format. (The trainer's modules are being moved into
``deltahands.training``; only the imports below follow them.)"""

from __future__ import annotations

from ..demos import DEMO_SEED, _minari, dataset_name  # noqa: F401  (the Minari format of `deltahands datasets record`)
from ..train import load_actor  # noqa: F401  (model.zip + vecnormalize.pkl + config.yaml, or an RLlib run)
