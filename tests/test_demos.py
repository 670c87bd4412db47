"""Demonstrations (Minari datasets of the scripted policies), the trainer's aids on a tiny
budget, `deltahands evaluate`, and checkpoint/resume of `deltahands train`."""

import json
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import yaml

from deltahands import tasks
from deltahands.training import demos, runs, train

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize(
    "name, control", [("cube", "actuators"), ("cap", "actuators"), ("cloth", "actuators"), ("cap", "synergy:circle")]
)
def test_a_recorded_dataset_loads_and_replays_from_its_seeds(tmp_path, name, control):
    entry = tasks.get(name)
    kw = {"max_episode_steps": 40} if name == "cap" else {}
    s = demos.record(name, "paper-9", control, episodes=2, out=str(tmp_path), env_kwargs=kw)
    d = demos.load(s["path"])
    assert len(d.lengths) == 2 and d.observations.shape[0] == d.actions.shape[0] == sum(d.lengths)
    assert d.seeds == [demos.DEMO_SEED, demos.DEMO_SEED + 1]
    if control.startswith("synergy"):
        assert s["latent_fit_error_m"]["max"] >= 0
    # Replaying the actions from the seeds reproduces the observations exactly.
    env = gym.make(entry.id, **d.env_kwargs)
    for e, seed in zip(d.episodes, d.seeds, strict=False):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, e.observations[0])
        for k, a in enumerate(e.actions):
            obs, *_ = env.step(a)
            np.testing.assert_array_equal(obs, e.observations[k + 1])


def test_demo_states_restore_into_the_training_env(tmp_path):
    s = demos.record(
        "cloth", "paper-9", "actuators", episodes=2, out=str(tmp_path), env_kwargs={"action_mode": "delta"}
    )
    d = demos.load(s["path"])
    states = demos.replay_states(d, points=(0.5, 0.9))
    assert len(states) == 4
    venv = gym.make_vec(
        "DeltaHands/ClothFold-v0", num_envs=2, vectorization_mode="vector_entry_point", action_mode="delta"
    )
    venv.reset(seed=0)
    obs = venv.set_state(1, states[1])
    assert venv.unwrapped.elapsed_steps(1) == round(0.9 * d.lengths[0])
    assert np.isfinite(obs).all()


def _tiny_cloth_cfg(**aids):
    cfg = train.load_config(task="cloth")
    cfg.update(num_envs=8, total_timesteps=1024, seed=0)
    cfg["ppo"].update(n_steps=64, batch_size=256, n_epochs=1)
    cfg["eval"] = {"every_timesteps": 10**9, "episodes_during": 8, "episodes_final": 16, "seed": 1_000_000}
    cfg["aids"] = aids
    return cfg


def test_behaviour_cloning_folds_the_cloth_on_a_tiny_budget(tmp_path):
    """The aids in CI: a small dataset recorded here and behaviour cloning on it, no PPO
    phase; the policy beats doing nothing (normalised performance about 0) on 16 held-out
    episodes. DART noise 0.1 rather than the shipped 0.05: with only 60 episodes the wider
    state coverage is what makes the clone hold on unseen cloths (measured: 0.37 to 0.47
    on three sets of 16 seeds with 0.1; 0.14 to 0.26 with 0.05)."""
    t0 = time.time()
    cfg = _tiny_cloth_cfg(demos={"episodes": 60, "noise": 0.1}, bc={"enabled": True, "epochs": 40})
    cfg["total_timesteps"] = 0
    s = train.train(cfg, str(tmp_path / "run"), progress_bar=False)
    assert s["aids"] == {"bc": True, "bc_during": False, "curriculum": False}
    assert s["aid_report"]["bc"]["nll_last"] < s["aid_report"]["bc"]["nll_first"]
    r = runs.evaluate_run(str(tmp_path / "run"), episodes=16)
    assert r["metrics"]["normalized_performance"] >= 0.2, r
    print(f"BC on 60 demos, record + clone + evaluate: {time.time() - t0:.0f} s")


def test_aids_keys_are_checked():
    from deltahands.errors import ConfigError
    from deltahands.training import aids

    with pytest.raises(ConfigError, match="aids.bc.epoch"):
        aids.settings({"aids": {"bc": {"epoch": 3}}})
    with pytest.raises(ConfigError, match="aids.dagger"):
        aids.settings({"aids": {"dagger": {}}})
    assert aids.settings({})["bc"]["enabled"] is False


def test_evaluate_prints_one_json_line(tmp_path):
    cfg = train.load_config(task="cube")
    cfg.update(num_envs=4, total_timesteps=256, seed=1)
    cfg["ppo"].update(n_steps=32, batch_size=64, n_epochs=1)
    cfg["eval"] = {"every_timesteps": 10**9, "episodes_during": 4, "episodes_final": 4, "seed": 1_000_000}
    cfg["env"]["max_episode_steps"] = 20
    train.train(cfg, str(tmp_path / "run"), progress_bar=False)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "deltahands.cli",
            "evaluate",
            str(tmp_path / "run"),
            "--episodes",
            "6",
            "--seed",
            "7",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    lines = out.strip().splitlines()
    assert len(lines) == 1
    r = json.loads(lines[0])
    assert r["episodes"] == 6 and 0.0 <= r["success_rate"] <= 1.0 and np.isfinite(r["mean_return"])
    again = runs.evaluate_run(str(tmp_path / "run"), episodes=6, seed=7)
    assert again["success_rate"] == r["success_rate"] and again["mean_return"] == pytest.approx(r["mean_return"])


def test_a_killed_run_resumes_to_the_uninterrupted_schedule(tmp_path):
    cfg = train.load_config(task="cube")
    # Long enough that a fast machine is still training when the signal arrives.
    cfg.update(num_envs=4, total_timesteps=32768, seed=3)
    cfg["ppo"].update(n_steps=64, batch_size=128, n_epochs=1)
    cfg["eval"] = {"every_timesteps": 1024, "episodes_during": 4, "episodes_final": 4, "seed": 1_000_000}
    cfg["checkpoint"] = {"every_timesteps": 512}
    cfg["env"]["max_episode_steps"] = 30
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    whole = train.train(yaml.safe_load(path.read_text()), str(tmp_path / "whole"), progress_bar=False)
    run = tmp_path / "killed"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "deltahands.cli",
            "train",
            "--config",
            str(path),
            "--run-dir",
            str(run),
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    # Half-way: once a checkpoint exists and some evaluations are done.
    deadline = time.time() + 600
    while not (run / "checkpoint" / "latest.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 130, out
    assert "--resume" in out and not (run / "summary.json").exists()
    r = subprocess.run(
        [sys.executable, "-m", "deltahands.cli", "train", "--resume", str(run), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    resumed = json.loads((run / "summary.json").read_text())
    assert resumed["timesteps"] == whole["timesteps"]
    assert yaml.safe_load((run / "config.yaml").read_text()) == yaml.safe_load(
        (tmp_path / "whole" / "config.yaml").read_text()
    )
    a = (tmp_path / "whole" / "eval.csv").read_text().splitlines()
    b = (run / "eval.csv").read_text().splitlines()
    steps = lambda lines: [int(x.split(",")[0]) for x in lines[1:]]
    assert steps(a) == steps(b)  # each evaluation once, on the same schedule


def test_the_committed_cloth_model_reproduces_its_success_rate():
    """training/README.md reports 85% success for the committed headline model on the 100
    held-out seeds 1,000,000 to 1,000,099; the simulator is deterministic, so the same
    build gives exactly that, and another machine within two binomial standard errors."""
    run = os.path.join(os.path.dirname(__file__), "..", "training", "results", "cloth_fold", "headline")
    r = runs.evaluate_run(run, episodes=100, seed=1_000_000)
    assert r["episodes"] == 100 and r["physics_errors"] == 0
    assert abs(r["success_rate"] - 0.85) <= 2 * (0.85 * 0.15 / 100) ** 0.5, r
