"""Ray RLlib (the [rllib] extra; docs/rllib.md), on a two-node Ray cluster started on this
machine the way a real one is: a head node and a second node, each a raylet of its own with
one CPU, so that two env runners run one on each node. `.ci/run` runs this file in the
second venv (gymnasium 1.2.2, RLlib's pin); without ray it is skipped.

The three failures of a new user (issue 22) each have a test here: the plain id on remote env
runners (NamespaceNotFound in the workers), the env class with RLlib's positional env_config
(TypeError), and the vector mode's episode lengths (one step lost per episode in same-step
mode, which the last test shows the length check would catch)."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")

import deltahands as dh  # noqa: E402
import deltahands.training.rllib as dr  # noqa: E402
from deltahands.training.train import load_config  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    ray.init(address=c.address)
    try:
        yield c
    finally:
        ray.shutdown()
        c.shutdown()


def cap_config(**overrides):
    """The cap's shipped config, cut to seconds: 4 envs, 20-step fragments and episodes."""
    small = {
        "num_envs": 4,
        "env.max_episode_steps": 20,
        "ppo.n_steps": 20,
        "ppo.batch_size": 40,
        "ppo.n_epochs": 1,
        "ppo.policy_kwargs.net_arch": [32, 32],
    }
    return load_config(None, {**small, **overrides}, task="cap")


def runner_nodes(algo):
    return algo.env_runner_group.foreach_env_runner(
        lambda w: ray.get_runtime_context().get_node_id(), local_env_runner=False
    )


def test_every_task_is_registered_with_tune():
    from ray.tune.registry import ENV_CREATOR, _global_registry

    assert dr.register_envs() == [e.id for e in dh.tasks.entries()]
    for e in dh.tasks.entries():
        assert _global_registry.contains(ENV_CREATOR, e.id)


def test_the_creator_returns_the_native_vector_env_in_next_step_mode():
    from gymnasium.vector import AutoresetMode

    vec = dr.make_env("DeltaHands/CapTwist-v0", {"num_envs": 3, "max_episode_steps": 20, "hand": "paper-12"})
    native = vec.unwrapped
    assert isinstance(native, dh.envs.cap.CapTwistVectorEnv)
    assert (vec.num_envs, native.num_threads, native.max_episode_steps, native.hand.name) == (3, 1, 20, "paper-12")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    single = dr.make_env("DeltaHands/CapTwist-v0", {"max_episode_steps": 20})
    assert isinstance(single.unwrapped, dh.envs.cap.CapTwistEnv) and single.spec.max_episode_steps == 20
    with pytest.raises(dh.ArgumentError, match="autoreset_mode.*NextStep"):
        dr.make_env("DeltaHands/CapTwist-v0", {"num_envs": 2, "autoreset_mode": "SameStep"})


def test_env_runners_get_disjoint_seeds():
    """RLlib resets runner k with seed + k: its batch is then slice k of one batch."""
    whole, _ = gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=9, vectorization_mode="vector_entry_point").reset(
        seed=21
    )
    for k in range(3):
        obs, _ = dr.make_env("DeltaHands/CubeReposition-v0", {"num_envs": 3}).reset(seed=7 + k)
        assert np.array_equal(obs, whole[3 * k : 3 * k + 3])


def test_the_ppo_config_comes_from_the_task_yaml():
    cfg = load_config(
        None,
        {"rllib": {"training": {"kl_coeff": 0.3}, "rl_module": {"model_config": {"fcnet_activation": "relu"}}}},
        task="cube",
    )
    s = dr.rllib_settings(cfg, num_env_runners=3)
    p = cfg["ppo"]
    assert s["environment"] == {
        "env": "DeltaHands/CubeReposition-v0",
        "env_config": cfg["env"],
        "normalize_actions": False,
        "clip_actions": False,
    }
    assert s["env_runners"]["num_envs_per_env_runner"] == 22  # 64 envs over 3 runners, rounded up
    assert s["env_runners"]["rollout_fragment_length"] == p["n_steps"]
    t = s["training"]
    assert t["train_batch_size_per_learner"] == p["n_steps"] * 22 * 3
    assert (t["lr"], t["gamma"], t["lambda_"], t["clip_param"], t["minibatch_size"], t["num_epochs"]) == (
        p["learning_rate"],
        p["gamma"],
        p["gae_lambda"],
        p["clip_range"],
        p["batch_size"],
        p["n_epochs"],
    )
    assert (
        t["entropy_coeff"],
        t["vf_loss_coeff"],
        t["grad_clip"],
        t["vf_clip_param"],
        t["use_kl_loss"],
        t["kl_coeff"],
    ) == (p["ent_coef"], p["vf_coef"], p["max_grad_norm"], float("inf"), False, 0.3)
    assert s["rl_module"]["model_config"] == {
        "fcnet_hiddens": [256, 256],
        "fcnet_activation": "relu",
        "vf_share_layers": False,
        "free_log_std": True,
    }
    assert (s["log_std_init"], s["observation_filter"], s["debugging"]["seed"]) == (-1.0, {"clip_by_value": 10.0}, 0)
    config = dr.ppo_config(cfg, 3)
    assert (config.env, config.num_env_runners, config.gym_env_vectorize_mode, config.lr, config.kl_coeff) == (
        "DeltaHands/CubeReposition-v0",
        3,
        "vector_entry_point",
        p["learning_rate"],
        0.3,
    )
    assert dr.rllib_settings(cfg, 0)["env_runners"]["num_envs_per_env_runner"] == 64
    with pytest.raises(dh.ArgumentError, match="num_env_runners"):
        dr.rllib_settings(cfg, -1)


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"ppo.use_sde": True}, "use_sde"),
        ({"ppo.policy_kwargs.ortho_init": False}, "ortho_init"),
        (
            {"num_envs": 8},
            r"ppo.batch_size \(2048\) must be at most the train batch, ppo.n_steps x num_envs \(64 x 8 = 512\)",
        ),
        ({"rllib": {"sampling": {}}}, "allowed methods"),
        ({"rllib": {"training": {"no_such_argument": 1}}}, r"PPOConfig.training\(\)"),
    ],
)
def test_config_errors_name_the_key(overrides, match):
    cfg = load_config(None, overrides, task="cube")
    with pytest.raises(dh.ConfigError, match=match):
        dr.ppo_config(cfg, 1)


def test_plain_id_on_remote_env_runners(cluster):
    """Failure 1: `config.environment("DeltaHands/CubeReposition-v0")` with remote env runners,
    which never import deltahands (`NamespaceNotFound` in each, `IndexError` in the driver):
    RLlib's default single-env mode, one runner on each node, the cube for 3 iterations (of
    64 steps per env: with 32-step episodes each iteration ends some, so reports a return)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (
        PPOConfig()
        .environment("DeltaHands/CubeReposition-v0", env_config={"action_mode": "delta", "max_episode_steps": 32})
        .env_runners(num_env_runners=2, num_envs_per_env_runner=2)
        .training(train_batch_size_per_learner=256, minibatch_size=128, num_epochs=2)
        .rl_module(model_config={"fcnet_hiddens": [64, 64]})
    )
    algo = config.build_algo()
    try:
        assert len(set(runner_nodes(algo))) == 2
        assert algo.env_runner_group.foreach_env_runner(
            lambda w: w.env.unwrapped.envs[0].unwrapped.num_threads, local_env_runner=False
        ) == [1, 1]
        returns = [algo.train()["env_runners"]["episode_return_mean"] for _ in range(3)]
        assert np.isfinite(returns).all()
    finally:
        algo.stop()


def test_train_command_on_the_cluster(cluster, tmp_path, capsys):
    """`deltahands train --backend rllib --address ADDR` in a new driver process, env runners
    on both nodes; the run directory's checkpoint gives the policy back without a cluster,
    it scores what the run scored, `deltahands enjoy` replays it and `deltahands evaluate`
    evaluates it (deterministic and stochastic)."""
    run = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "deltahands.cli",
        "train",
        "--backend",
        "rllib",
        "--address",
        cluster.address,
        "--num-env-runners",
        "2",
        "--timesteps",
        "1500",
        "--run-dir",
        str(run),
        "--no-progress",
    ]
    cmd += [
        "--set",
        "num_envs=8",
        "--set",
        "ppo.n_steps=64",
        "--set",
        "ppo.batch_size=256",
        "--set",
        "eval.every_timesteps=1000",
        "--set",
        "eval.episodes_during=8",
        "--set",
        "eval.episodes_final=16",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-6000:]
    assert "success rate on 16 held-out episodes" in r.stdout
    for f in [
        "config.yaml",
        "rllib.yaml",
        "eval.csv",
        "progress.csv",
        "learning_curve.png",
        "summary.json",
        "checkpoint/rllib_checkpoint.json",
    ]:
        assert (run / f).exists(), f
    s = json.loads((run / "summary.json").read_text())
    assert (
        s["backend"],
        s["num_env_runners"],
        s["num_envs_per_env_runner"],
        s["ray_nodes"],
        s["env_runner_nodes"],
    ) == ("rllib", 2, 4, 2, 2)
    assert s["timesteps"] >= 1500
    rows = (run / "progress.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 and all(np.isfinite(float(x.split(",")[2])) for x in rows[1:])
    curve = (run / "eval.csv").read_text().splitlines()
    assert (
        curve[0] == "timesteps,success_rate,goal_distance,wall_time" and len(curve) == 1 + 3
    )  # at 0, after 1000, final
    cfg, policy = dr.load_policy(str(run))
    rate, metrics = dr.evaluate(policy, cfg, 16, cfg["eval"]["seed"])
    assert (rate, metrics["goal_distance"]) == (s["success_rate"], s["final_pose_error_m"])
    from deltahands.cli import main
    from deltahands.training.enjoy import enjoy
    from deltahands.training.runs import evaluate_run

    assert len(enjoy(str(run), episodes=1, trust_pickles=True)) > 10  # the replay reads the RLlib run too
    # `deltahands evaluate` too: the first episode of each of 4 envs seeded 7 to 10.
    r = evaluate_run(str(run), episodes=4, seed=7, trust_pickles=True)
    with pytest.raises(dh.ArgumentError, match="trust-pickles"):
        evaluate_run(str(run), episodes=1)
    env = gym.make_vec(
        cfg["env_id"], num_envs=4, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **cfg["env"]
    )
    obs, _ = env.reset(seed=7)
    finals, alive = [None] * 4, np.ones(4, bool)
    while alive.any():
        obs, _, term, trunc, info = env.step(policy(obs))
        for i in np.flatnonzero((term | trunc) & alive):
            finals[i], alive[i] = {k: info["final_info"][k][i].item() for k in env.info_keys}, False
    assert (r["episodes"], r["success_rate"]) == (4, np.mean([f["is_success"] for f in finals]))
    assert r["metrics"] == pytest.approx(dh.tasks.get(cfg["env_id"]).metrics(finals), rel=1e-9)
    assert main(["evaluate", str(run), "--episodes", "4", "--seed", "7", "--stochastic", "--json"]) == 2  # no trust
    assert (
        main(["evaluate", str(run), "--episodes", "4", "--seed", "7", "--stochastic", "--json", "--trust-pickles"]) == 0
    )
    out = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert (out["episodes"], out["deterministic"]) == (4, False) and out["metrics"] != r["metrics"]


def test_vector_mode_episode_lengths_on_two_nodes(cluster):
    """Failure 3, the issue's check: PPO on CapTwist with max_episode_steps=20 and 2 env
    runners (one per node) records episodes of exactly 20 steps over 2 iterations."""
    algo = dr.ppo_config(cap_config(), num_env_runners=2).build_algo()
    try:
        assert len(set(runner_nodes(algo))) == 2
        # The config's log_std_init, in the learner and in both runners.
        assert (algo.get_module().pi.log_std == -1.0).all()
        assert (
            algo.env_runner_group.foreach_env_runner(lambda w: w.module.pi.log_std.tolist(), local_env_runner=False)
            == [[-1.0] * 9] * 2
        )
        for _ in range(2):
            er = algo.train()["env_runners"]
            assert er["num_episodes"] >= 4
            assert er["episode_len_mean"] == er["episode_len_min"] == er["episode_len_max"] == 20
    finally:
        algo.stop()


def test_env_class_with_positional_env_config(cluster):
    """Failure 2: `config.environment(EnvClass, env_config=...)` in RLlib's single-env mode
    passes the env_config positionally (`TypeError: __init__() takes 1 positional argument`)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (
        PPOConfig()
        .environment(dh.envs.cap.CapTwistEnv, env_config={"max_episode_steps": 20, "hand": "paper-12"})
        .env_runners(num_env_runners=0, num_envs_per_env_runner=2)
        .training(train_batch_size_per_learner=80, minibatch_size=40, num_epochs=1)
        .rl_module(model_config={"fcnet_hiddens": [32]})
    )
    algo = config.build_algo()
    try:
        env = algo.env_runner.env.unwrapped
        assert isinstance(env, gym.vector.SyncVectorEnv) and env.envs[0].unwrapped.hand.name == "paper-12"
        er = algo.train()["env_runners"]
        assert er["episode_len_mean"] == 20
    finally:
        algo.stop()


def test_same_step_vector_env_would_lose_a_step_per_episode(cluster):
    """Why the creator sets NEXT_STEP: the same vector env in same-step mode (Gymnasium's
    "module:id" form, RLlib's vector entry point, the mode asked for) gives 19-step episodes,
    so the length check above does catch the failure. (Next-step is also the env's own
    default since 2026-12-24.)"""
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (
        PPOConfig()
        .environment(
            "deltahands:DeltaHands/CapTwist-v0",
            env_config={"max_episode_steps": 20, "num_threads": 1, "autoreset_mode": "same_step"},
        )
        .env_runners(num_env_runners=0, num_envs_per_env_runner=4, gym_env_vectorize_mode="vector_entry_point")
        .training(train_batch_size_per_learner=160, minibatch_size=80, num_epochs=1)
        .rl_module(model_config={"fcnet_hiddens": [32]})
    )
    algo = config.build_algo()
    try:
        er = algo.train()["env_runners"]
        assert er["episode_len_min"] == 19 and er["episode_len_mean"] < 20
    finally:
        algo.stop()


def test_a_cluster_without_cpus_for_the_env_runners_is_refused(cluster, tmp_path):
    with pytest.raises(dh.ArgumentError, match="3 env runners need 3 CPUs.*has 2 free"):
        dr.train(cap_config(), str(tmp_path / "run"), num_env_runners=3)
    with pytest.raises(dh.ArgumentError, match="1 env runners and 2 learners need 3 CPUs"):
        dr.train(cap_config(rllib={"learners": {"num_learners": 2}}), str(tmp_path / "run"), num_env_runners=1)
    with pytest.raises(dh.ArgumentError, match="not an RLlib PPO checkpoint"):
        dr.Policy.from_checkpoint(str(tmp_path))
