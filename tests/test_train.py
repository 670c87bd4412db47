"""CI smoke-training: a short PPO run ends closer to the goal than the initial policy and the
do-nothing policy, by at least 20% of the final goal distance, on the same held-out seeds.
The goal is a pose, so its distance is the position error plus 0.05 m/rad times the yaw error
(0.1 rad counts as 5 mm, as in the success thresholds)."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from deltahands.training.evaluation import evaluate_config, model_actor
from deltahands.training.runs import load_run
from deltahands.training.train import load_config, train


def test_smoke_training_beats_initial_and_do_nothing(tmp_path):
    cfg = load_config(
        None,
        {
            "total_timesteps": 200_000,
            "eval.every_timesteps": 10**9,
            "eval.episodes_during": 64,
            "eval.episodes_final": 64,
        },
    )
    run = tmp_path / "run"
    s = train(cfg, str(run), progress_bar=False)
    for f in [
        "model.zip",
        "vecnormalize.pkl",
        "config.yaml",
        "progress.csv",
        "eval.csv",
        "learning_curve.png",
        "summary.json",
    ]:
        assert (run / f).exists(), f
    assert json.loads((run / "summary.json").read_text())["timesteps"] >= 200_000

    cfg2, model, norm = load_run(str(run))
    trained = s["final_pose_error_m"]
    # The initial policy: a fresh model with the same seed, deterministic.
    from stable_baselines3 import PPO

    init = PPO("MlpPolicy", norm, seed=cfg["seed"], device="cpu", **cfg["ppo"])
    initial = evaluate_config(model_actor(init, norm), cfg, 64, cfg["eval"]["seed"]).curve_value
    # Do nothing: in delta mode a zero action holds every actuator where it is.
    zero = lambda o: np.zeros((o.shape[0], 9), np.float32)
    nothing = evaluate_config(zero, cfg, 64, cfg["eval"]["seed"]).curve_value
    print(
        f"final pose error: trained {trained * 1e3:.2f} mm, initial {initial * 1e3:.2f} mm, do-nothing "
        f"{nothing * 1e3:.2f} mm"
    )
    assert trained <= 0.8 * initial and trained <= 0.8 * nothing
