"""Hostile training configs and files (issue: hostile input): each gets a ConfigError or
ArgumentError naming what is wrong, before anything is allocated, stepped or written, and
no error echoes a file's contents."""

from __future__ import annotations

import os

import gymnasium as gym
import pytest

import deltahands as dh
from deltahands.training.config import MAX_YAML_BYTES, parse_yaml, read_yaml_file
from deltahands.training.train import load_config

LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join('*' + p for _ in range(9))}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)


def test_a_billion_laughs_is_refused_before_it_expands():
    with pytest.raises(dh.ConfigError, match="expands to over 100,000 values"):
        parse_yaml(LAUGHS, "laughs")
    with pytest.raises(dh.ConfigError, match="invalid YAML"):
        parse_yaml("env_id: x\nenv: *nothing\n", "alias")
    # A recursive alias is bounded too, and a few shared settings are fine (the smoke suite).
    assert parse_yaml("a: &a [1, 2]\nb: *a\n", "shared") == {"a": [1, 2], "b": [1, 2]}


def test_duplicate_keys_are_an_error():
    with pytest.raises(dh.ConfigError, match=r"line 3.*'num_envs' is given twice"):
        parse_yaml("env_id: DeltaHands/CubeReposition-v0\nnum_envs: 8\nnum_envs: 64\n", "dup")


def test_deep_nesting_and_huge_text_are_refused():
    with pytest.raises(dh.ConfigError, match="nests too deeply|invalid YAML"):
        parse_yaml("[" * 100_000 + "]" * 100_000, "deep")
    with pytest.raises(dh.ConfigError, match="kB"):
        parse_yaml("#" * (MAX_YAML_BYTES + 1), "big")


def test_a_config_path_must_be_a_small_regular_file(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(dh.ConfigError, match="not a regular file"):
        read_yaml_file(str(fifo))
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_YAML_BYTES + 10))
    with pytest.raises(dh.ConfigError, match="over"):
        read_yaml_file(str(big))
    secret = tmp_path / "secret.yaml"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n: :\n")
    with pytest.raises(dh.ConfigError) as e:
        load_config(str(secret))
    assert "root:x:0:0" not in str(e.value)


@pytest.mark.parametrize(
    "key, value, needle",
    [
        ("num_envs", 100_000_000, "num_envs: expected an integer in [1, 4096]"),
        ("total_timesteps", 10**12, "total_timesteps"),
        ("eval.episodes_final", 10**9, "eval.episodes_final"),
        ("ppo.n_steps", 10**9, "ppo.n_steps"),
        ("ppo.policy_kwargs.activation_fn", "swish", "activation_fn: allowed tanh"),
        ("ppo.policy_kwargs.log_std_init", 1e300, "log_std_init"),
        ("ppo.policy_kwargs.log_std_init", "big", "log_std_init"),
        ("ppo.policy_kwargs.net_arch", [10**9], "net_arch"),
        ("ppo.policy_kwargs.features_extractor_class", "os.system", "features_extractor_class: unknown key"),
        ("checkpoint.every_seconds", -1, "checkpoint.every_seconds"),
    ],
)
def test_bounds_of_the_training_config(key, value, needle):
    with pytest.raises(dh.ConfigError) as e:
        load_config(None, {key: value})
    assert needle in str(e.value)


def test_an_activation_by_name_trains(tmp_path):
    from deltahands.training.train import train

    cfg = load_config(None, {"total_timesteps": 16, "num_envs": 2, "ppo.n_steps": 8, "ppo.batch_size": 16})
    cfg["ppo"]["policy_kwargs"]["activation_fn"] = "relu"
    cfg["eval"].update(episodes_during=1, episodes_final=1)
    s = train(cfg, str(tmp_path / "run"), progress_bar=False)
    assert s["timesteps"] >= 16


def test_num_threads_and_num_envs_are_bounded():
    with pytest.raises(dh.ArgumentError, match="num_threads"):
        gym.make("DeltaHands/CubeReposition-v0", num_threads=100_000)
    with pytest.raises(dh.ArgumentError, match="num_envs"):
        gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=10**8)
