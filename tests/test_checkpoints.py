"""Atomic, verified, pickle-free checkpoints (deltahands.training.checkpoints): a torn one is
refused naming the file and the last good step, a full disk leaves nothing that looks
complete, and a resumed run continues from the checkpoint's state."""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

from deltahands.training import checkpoints  # noqa: E402
from deltahands.training.train import load_config, train  # noqa: E402


def _tiny(total=192, every=64):
    cfg = load_config(None, {"total_timesteps": total, "num_envs": 2, "ppo.n_steps": 16, "ppo.batch_size": 32})
    cfg["ppo"]["n_epochs"] = 1
    cfg["eval"] = {"every_timesteps": 10**6, "episodes_during": 1, "episodes_final": 1, "seed": 1_000_000}
    cfg["checkpoint"] = {"every_timesteps": every}
    return cfg


def test_a_run_keeps_two_verified_checkpoints_and_a_torn_one_is_refused(tmp_path):
    run = tmp_path / "run"
    train(_tiny(), str(run), progress_bar=False, keep_checkpoint=True)
    ck = str(run / "checkpoint")
    got = checkpoints.steps(ck)
    assert len(got) == 2 and got[0] == checkpoints.latest_step(ck)
    assert all(checkpoints.verify(ck, s) is None for s in got)
    assert not any(n.startswith(".tmp-") for n in os.listdir(ck))
    tensors, arrays, state, step = checkpoints.load(ck)
    assert step == got[0] and state["num_timesteps"] == step and "env_state_0" in arrays
    # Truncate a file of the latest: refused, naming it and the last good step.
    path = os.path.join(ck, f"step-{got[0]}", "arrays.safetensors")
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)
    with pytest.raises(
        checkpoints.CheckpointError, match=rf"arrays.safetensors.*last good checkpoint is step {got[1]}"
    ):
        checkpoints.load(ck)
    assert checkpoints.load(ck, got[1])[3] == got[1]


def test_resume_from_a_checkpoint_reaches_the_same_step(tmp_path):
    run = tmp_path / "run"
    whole = train(_tiny(), str(tmp_path / "whole"), progress_bar=False)
    train(_tiny(total=96), str(run), progress_bar=False, keep_checkpoint=True)
    # A run stopped after its 96 steps, continued to 192 from its checkpoint at 64.
    import yaml

    cfg = yaml.safe_load((run / "config.yaml").read_text())
    cfg["total_timesteps"] = 192
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    os.remove(run / "summary.json")
    s = train(cfg, str(run), progress_bar=False, resume=True)
    assert s["timesteps"] == whole["timesteps"]


def _mount_tmpfs(path, size):
    os.makedirs(path, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    return r.returncode == 0


def test_a_full_disk_leaves_the_last_complete_checkpoint(tmp_path):
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "1200k"):
        pytest.skip("cannot mount a small tmpfs here (not root?)")
    try:
        ck = str(disk / "checkpoint")
        big = {"policy": {"w": __import__("torch").zeros(100_000)}, "optimizer": {}}
        state = {"num_timesteps": 1}
        checkpoints.save(ck, 1, big, {"a": np.zeros(10)}, state)  # 400 kB: fits
        with pytest.raises(checkpoints.CheckpointError, match=r"step 2 .*last complete checkpoint is step 1"):
            checkpoints.save(
                ck,
                2,
                {"policy": {"w": __import__("torch").zeros(300_000)}, "optimizer": {}},
                {"a": np.zeros(10)},
                state,
            )
        assert checkpoints.latest_step(ck) == 1 and checkpoints.verify(ck, 1) is None
        assert not any(n.startswith(".tmp-") for n in os.listdir(ck)) and not os.path.exists(os.path.join(ck, "step-2"))
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def test_an_old_pickled_checkpoint_is_not_loaded(tmp_path):
    from deltahands.errors import ArgumentError

    run = tmp_path / "run"
    (run / "checkpoint").mkdir(parents=True)
    (run / "checkpoint" / "state.pkl").write_bytes(b"\x80\x04crubbish")
    import yaml

    (run / "config.yaml").write_text(yaml.safe_dump(_tiny()))
    with pytest.raises(ArgumentError, match="old pickled format"):
        train(_tiny(), str(run), progress_bar=False, resume=True)
