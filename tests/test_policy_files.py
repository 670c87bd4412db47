"""The pickle-free run format (deltahands.training.policy_files): it acts exactly as the SB3
model it was written from, refuses tampered files, and no project command unpickles a run
directory's files."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

from deltahands.errors import ArgumentError  # noqa: E402
from deltahands.training import policy_files  # noqa: E402
from deltahands.training.runs import load_actor  # noqa: E402

HEADLINE = os.path.join(os.path.dirname(__file__), "..", "training", "results", "cube_reposition", "headline")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from deltahands.sb3 import make_vec_env

    d = tmp_path_factory.mktemp("run")
    venv = VecNormalize(make_vec_env("DeltaHands/CubeReposition-v0", num_envs=4, seed=0), clip_obs=5.0)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=16,
        batch_size=32,
        n_epochs=1,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [32, 16]},
    )
    model.learn(64)  # moves the weights and the normalisation statistics away from their start
    policy_files.save_policy(str(d), model, venv)
    (d / "config.yaml").write_text("env_id: DeltaHands/CubeReposition-v0\nenv: {hand: paper-9}\nnum_envs: 4\n")
    obs = np.random.default_rng(1).normal(0, 0.05, (300, venv.observation_space.shape[0])).astype(np.float32)
    return d, model, venv, obs


def test_the_files_act_exactly_as_the_model(tiny_run):
    d, model, venv, obs = tiny_run
    want = model.predict(venv.normalize_obs(obs), deterministic=True)[0]
    cfg, act = load_actor(str(d))
    np.testing.assert_array_equal(act(obs), want)
    assert cfg["env_id"] == "DeltaHands/CubeReposition-v0"


def _copy(src, dst):
    shutil.copytree(src, dst)
    return str(dst)


def test_tampered_files_are_refused_with_a_reason(tiny_run, tmp_path):
    d, *_ = tiny_run
    bad = _copy(d, tmp_path / "a")
    with open(os.path.join(bad, "policy.safetensors"), "r+b") as f:
        f.seek(-4, 2)
        f.write(b"\x00\x00\x80\x7f")
    with pytest.raises(ArgumentError, match="SHA-256"):
        load_actor(bad)
    bad = _copy(d, tmp_path / "b")
    meta = json.loads(open(os.path.join(bad, "policy.json")).read())
    meta["hidden"] = [10**9]
    open(os.path.join(bad, "policy.json"), "w").write(json.dumps(meta))
    with pytest.raises(ArgumentError, match="hidden"):
        load_actor(bad)
    bad = _copy(d, tmp_path / "c")
    meta = json.loads(open(os.path.join(bad, "policy.json")).read())
    meta["normalize"]["mean"] = meta["normalize"]["mean"][:3]
    open(os.path.join(bad, "policy.json"), "w").write(json.dumps(meta))
    with pytest.raises(ArgumentError, match="normalize"):
        load_actor(bad)
    bad = _copy(d, tmp_path / "d")
    open(os.path.join(bad, "policy.json"), "w").write("{not json")
    with pytest.raises(ArgumentError, match="not valid JSON"):
        load_actor(bad)


class _Boom:
    """A pickle that runs code when loaded: it creates a file."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_crafted_pickle_in_a_run_directory_is_never_executed(tmp_path):
    import pickle
    import zipfile

    run = tmp_path / "run"
    shutil.copytree(HEADLINE, run)
    marker = tmp_path / "pwned"
    payload = pickle.dumps(_Boom(str(marker)))
    (run / "vecnormalize.pkl").write_bytes(payload)
    with zipfile.ZipFile(run / "model.zip", "w") as z:
        z.writestr("data", payload)
        z.writestr("policy.pth", payload)
    for cmd in (["evaluate", str(run), "--episodes", "2", "--json"], ["enjoy", str(run), "--episodes", "1"]):
        r = subprocess.run([sys.executable, "-m", "deltahands.cli", *cmd], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        assert not marker.exists(), cmd
    # Without the pickle-free files the run is refused, still without unpickling anything.
    os.remove(run / "policy.safetensors")
    r = subprocess.run(
        [sys.executable, "-m", "deltahands.cli", "evaluate", str(run)], capture_output=True, text=True, timeout=600
    )
    assert r.returncode != 0 and "convert_run" in r.stderr and not marker.exists()
