"""Clients on their own defaults (issue: every client on its defaults): Gymnasium 1.x's
next-step autoreset on the default `make_vec`, its vector wrappers, and probing clients
such as torchrl, which expect an unknown keyword argument to raise `TypeError`."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import deltahands as dh
from deltahands.envs import ENV_IDS


def _cleanrl_loop(envs, steps=40, seed=5):
    """CleanRL's PPO rollout, written for Gymnasium 1.x: next_obs is the next step's
    observation; an episode's end is read from the flags of the step that ends it."""
    rng = np.random.default_rng(0)
    next_obs, _ = envs.reset(seed=seed)
    out = []
    for _ in range(steps):
        action = rng.uniform(-1, 1, envs.action_space.shape).astype(np.float32)
        next_obs, reward, terminations, truncations, infos = envs.step(action)
        out.append((next_obs.copy(), np.asarray(reward, np.float64), terminations.copy(), truncations.copy()))
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_next_step_loop_on_the_default_make_vec_equals_gymnasium_s_sync_vector_env(env_id):
    kw = {"hand": "paper-9", "task_config": {"max_episode_steps": 12}}
    native = gym.make_vec(env_id, num_envs=3, **kw)
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    sync = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kw)
    a, b = _cleanrl_loop(native), _cleanrl_loop(sync)
    ends = 0
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
        ends += int((x[2] | x[3]).sum())
    assert ends >= 3, "the loop should cross episode ends"


def test_gymnasium_vector_wrappers_run_on_the_default_make_vec():
    from gymnasium.wrappers import vector as vw

    for wrap in (vw.NormalizeObservation, vw.NormalizeReward, vw.RecordEpisodeStatistics, vw.ClipAction):
        env = wrap(gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=2, task_config={"max_episode_steps": 4}))
        env.reset(seed=0)
        for _ in range(6):
            env.step(np.zeros(env.action_space.shape, np.float32))
        env.close()


def test_make_vec_with_wrappers_takes_the_sync_path():
    # Gymnasium refuses wrappers= with a vector entry point before calling it; the sync
    # vectorisation is the documented way.
    with pytest.raises(gym.error.Error, match="wrappers"):
        gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=2, wrappers=[gym.wrappers.RecordEpisodeStatistics])
    env = gym.make_vec(
        "DeltaHands/CubeReposition-v0",
        num_envs=2,
        vectorization_mode="sync",
        wrappers=[gym.wrappers.RecordEpisodeStatistics],
    )
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, np.float32))


def test_an_unknown_keyword_is_a_type_error_as_probing_clients_expect():
    # torchrl's GymEnv probes optional keyword arguments (frameskip, ...) and drops one
    # that raises TypeError; the error is still deltahands' ArgumentError naming it.
    for make in (
        lambda **k: gym.make("DeltaHands/CubeReposition-v0", **k),
        lambda **k: gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=1, **k),
    ):
        with pytest.raises(TypeError, match="frameskip") as e:
            make(frameskip=4)
        assert isinstance(e.value, dh.ArgumentError)


def _torchrl_probe(env_id, **kwargs):
    """What torchrl's GymEnv does with an optional keyword argument it is not sure the env
    takes: try it, and on TypeError make the env without it."""
    try:
        return gym.make(env_id, **kwargs)
    except TypeError:
        kwargs.pop("frameskip", None)
        return gym.make(env_id, **kwargs)


def test_the_torchrl_probe_makes_the_env():
    env = _torchrl_probe("DeltaHands/CubeReposition-v0", frameskip=1, hand="paper-5")
    assert env.unwrapped.hand.num_actuators == 5


def test_torchrl_gym_env_and_gym_wrapper_when_installed():
    torchrl_envs = pytest.importorskip(
        "torchrl.envs", reason="torchrl is not installed (the probe test above mimics it)"
    )
    env = torchrl_envs.GymEnv("DeltaHands/CubeReposition-v0")
    td = env.rollout(3)
    assert td["next", "reward"].shape[0] == 3
    wrapped = torchrl_envs.GymWrapper(gym.make("DeltaHands/CubeReposition-v0"))
    assert wrapped.rollout(2)["next", "reward"].shape[0] == 2


# --- The command line never loses a run; any hand works where a hand is named -------------


def _cli(*args, cwd=None, timeout=900):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "deltahands.cli", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd
    )


TINY = ["--set", "num_envs=2", "--set", "ppo.n_steps=16", "--set", "ppo.batch_size=32", "--set", "ppo.n_epochs=1"]
TINY += ["--set", "eval.episodes_during=2", "--set", "eval.episodes_final=2", "--set", "eval.every_timesteps=1000000"]


@pytest.fixture(scope="module")
def toml_hand(tmp_path_factory):
    d = tmp_path_factory.mktemp("hand")
    path = d / "my hand.v2.toml"
    path.write_text(dh.HandSpec.preset("paper-9").to_toml().replace('name = "paper-9"', 'name = "mine"'))
    return str(path)


def test_train_twice_into_one_folder_refuses_and_keeps_the_first_model(tmp_path):
    run = tmp_path / "run"
    r = _cli("train", "--timesteps", "32", *TINY, "--run-dir", str(run), "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    first = (run / "policy.safetensors").read_bytes(), (run / "model.zip").read_bytes()
    assert not (run / "checkpoint").exists()  # removed once the final model is written
    again = _cli("train", "--timesteps", "1e2", *TINY, "--run-dir", str(run), "--no-progress")
    assert again.returncode != 0 and "--force" in again.stderr, again.stderr[-2000:]
    assert ((run / "policy.safetensors").read_bytes(), (run / "model.zip").read_bytes()) == first
    resumed = _cli("train", "--resume", str(run), "--no-progress")
    assert resumed.returncode != 0 and "finished run" in resumed.stderr
    forced = _cli("train", "--timesteps", "48", *TINY, "--run-dir", str(run), "--no-progress", "--force")
    assert forced.returncode == 0, forced.stderr[-3000:]
    assert json_load(run / "summary.json")["timesteps"] >= 48


def json_load(path):
    import json

    return json.loads(path.read_text())


@pytest.mark.parametrize("bad", ["0", "-5", "ten", "1.5"])
def test_bad_timesteps_exit_non_zero_and_leave_no_folder(tmp_path, bad):
    r = _cli("train", "--timesteps", bad, "--run-dir", str(tmp_path / "run"))
    assert r.returncode != 0 and "--timesteps" in r.stderr
    assert not (tmp_path / "run").exists()


def test_a_misspelled_hand_leaves_no_run_folder(tmp_path):
    r = _cli("train", "--hand", "paper-99", "--run-dir", str(tmp_path / "run"))
    assert r.returncode != 0 and "paper-99" in r.stderr
    assert not (tmp_path / "run").exists()


def test_datasets_record_with_a_toml_hand(tmp_path, toml_hand):
    import os

    minari = pytest.importorskip("minari")
    r = _cli(
        "datasets",
        "record",
        "--task",
        "cube",
        "--hand",
        toml_hand,
        "--episodes",
        "2",
        "--out",
        str(tmp_path),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    label = dh.hands.hand_label(toml_hand)
    assert label.startswith("my_hand_v2-") and len(label) == len("my_hand_v2-") + 8
    os.environ["MINARI_DATASETS_PATH"] = str(tmp_path)
    try:
        assert f"deltahands/cube-{label}-actuators-v0" in minari.list_local_datasets()
    finally:
        os.environ.pop("MINARI_DATASETS_PATH")


def test_train_the_cloth_with_a_toml_hand(tmp_path, toml_hand):
    aids = ["--set", "aids.demos.episodes=2", "--set", "aids.bc.epochs=1", "--set", "aids.curriculum.episodes=2"]
    run = tmp_path / "cloth"
    r = _cli(
        "train",
        "--task",
        "cloth",
        "--hand",
        toml_hand,
        "--timesteps",
        "32",
        *TINY,
        *aids,
        "--run-dir",
        str(run),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert (run / "policy.json").exists() and (run / "demos").is_dir()


def test_every_option_has_help_and_there_is_a_version():
    import argparse

    from deltahands.cli import build_parser

    def walk(p):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sp in a.choices.values():
                    yield from walk(sp)
            elif not isinstance(a, (argparse._HelpAction, argparse._VersionAction)):
                yield p.prog, a

    missing = [f"{prog} {a.dest}" for prog, a in walk(build_parser()) if not a.help]
    assert not missing, missing
    r = _cli("--version")
    assert r.returncode == 0 and r.stdout.startswith("deltahands ")
