"""Convert a trusted SB3 run directory to the pickle-free policy files.

    python -m deltahands.tools.convert_run RUN_DIR [RUN_DIR ...]

Reads `model.zip` and `vecnormalize.pkl` (SB3's formats: both are unpickled, which runs
code from the files, so only for runs you made or trust) and writes `policy.safetensors`
and `policy.json` beside them (`deltahands.training.policy_files`), which `deltahands
evaluate`, `enjoy` and the benchmark load without unpickling anything. It then checks
that the new files act exactly as the model on 256 observations of the run's env.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def convert(run_dir: str) -> dict:
    from ..training import policy_files
    from ..training.runs import load_run

    cfg, model, norm = load_run(run_dir)
    meta = policy_files.save_policy(run_dir, model, norm)
    obs = np.stack([norm.venv.reset()[0] for _ in range(4)])
    rng = np.random.default_rng(0)
    obs = np.concatenate([obs, obs[:1] + rng.normal(0, 0.05, (252, obs.shape[1])).astype(np.float32)])
    want = model.predict(norm.normalize_obs(obs), deterministic=True)[0]
    got = policy_files.load_actor(run_dir)(obs)
    if not np.array_equal(want, got):
        raise RuntimeError(f"{run_dir}: the converted policy differs from model.zip (max {np.abs(want - got).max()})")
    return meta


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deltahands.tools.convert_run", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="SB3 run directories you trust")
    args = p.parse_args(argv)
    for d in args.run_dirs:
        meta = convert(d)
        print(
            f"{d}: policy.safetensors + policy.json ({meta['obs_dim']} -> {meta['hidden']} -> "
            f"{meta['act_dim']}), identical actions"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
