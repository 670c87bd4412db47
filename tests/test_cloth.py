"""The cloth task's own checks: the scripted fold succeeds, the default cloth's corners are
within reach of two adjacent fingertips, a pinch lifted by the wrist carries the cloth and
opening lets go, a resting cloth stays flat and above the table, the levels and the
observation options work, bad arguments raise."""

import gymnasium as gym
import numpy as np
import pytest

import deltahands as dh
from deltahands.envs.cloth import time_limit
from deltahands.policies import ClothScriptedPolicy, evaluate_cloth_scripted

ENV = "DeltaHands/ClothFold-v0"


def test_scripted_fold_reaches_08_in_at_least_7_of_10_seeds():
    r = evaluate_cloth_scripted("paper-9", episodes=10, seed=1000)
    assert r["success"] >= 0.7, r
    assert r["max_steps"] <= time_limit(1), r


def test_scripted_two_folds_reach_08_in_at_least_7_of_10_seeds():
    # The second fold is the first one's gait turned a quarter turn, on the doubled strip.
    # Measured on 100 seeds (1000 to 1099): 92% reach the 0.8 success threshold, mean final
    # normalised performance 0.84 (one fold alone scores about 0.35 on this level's metric),
    # at most 150 steps; 9 of these 10.
    r = evaluate_cloth_scripted("paper-9", episodes=10, seed=1000, folds=2, max_episode_steps=time_limit(2))
    assert r["success"] >= 0.7, r
    assert r["max_steps"] <= time_limit(2), r


@pytest.mark.parametrize("side", [0.09, 0.095])
def test_corners_are_within_reach_of_two_adjacent_fingertips(side):
    # Two adjacent fingers (45 and 135 deg in the hand frame) put their contact-tip centres
    # over the two corners of one edge of the cloth (the palm over the edge's midpoint, the
    # other two fingers mirrored), with the paper-9 coupling: search the height and the
    # edge's offset from the palm for a pose whose projected actuators reach both corners
    # within 1 mm.
    hand = dh.HandSpec.preset("paper-9")
    _, rot = hand.finger_frames()
    offset = np.asarray(hand.tip["offset"])
    best = np.inf
    for hz in np.linspace(0.050, 0.075, 26):
        for y0 in np.linspace(0.0, 0.03, 31):
            h = side / 2
            tips = np.array([[h, y0, hz], [-h, y0, hz], [-h, -y0, hz], [h, -y0, hz]])
            platforms = tips - np.einsum("kij,j->ki", rot, offset)
            act, ok = hand.ik(platforms)
            if not ok[:2].all():
                continue
            reached = hand.fk(act) + np.einsum("kij,j->ki", rot, offset)
            best = min(best, np.linalg.norm(reached[:2] - tips[:2], axis=1).max())
    assert best < 0.001, f"closest approach to the corners {best * 1000:.2f} mm"


def _run_until(env, pol, obs, stop, limit=200):
    for _ in range(limit):
        obs, _, term, trunc, info = env.step(pol(obs))
        if stop(info) or term or trunc:
            return obs, info, term
    return obs, info, False


def test_wrist_lift_carries_the_cloth_and_opening_releases_it():
    env = gym.make(ENV, max_episode_steps=300)
    pol = ClothScriptedPolicy(env)
    obs, _ = env.reset(seed=7)
    layout = pol.layout
    # Halfway round the fold line the two corners of the moving edge are high in the air,
    # held between the fingertip pairs.
    obs, info, _ = _run_until(env, pol, obs, lambda i: pol.PHASES[pol.phase] == "carry" and pol.theta >= np.pi / 2)
    kp = obs[layout["cloth_keypoints"]].reshape(9, 3)
    assert info["pinched"] and info["held"] > 0
    assert kp[[0, 1], 2].min() > 0.02, kp[[0, 1]]
    # Opening the pinches lets go: nothing is held, and the cloth falls back flat.
    obs, info, term = _run_until(env, pol, obs, lambda i: i["released"])
    assert info["held"] == 0 and not info["pinched"]
    heights = env.unwrapped._batch.render_state(0)["cloth"][..., 2]
    assert heights.max() < 0.03


def test_resting_cloth_stays_flat_and_above_the_table():
    env = gym.make(ENV)
    obs, _ = env.reset(seed=3)
    m = env.unwrapped.hand.num_actuators
    hold = np.concatenate([obs[m : 2 * m] / 0.02 * 2 - 1, np.zeros(3)]).astype(np.float32)
    for _ in range(40):
        obs, _, term, trunc, info = env.step(hold)
        assert not term and not trunc
    x = env.unwrapped._batch.render_state(0)["cloth"]
    thickness = 0.001
    assert info["max_stretch"] < 0.05
    assert x[..., 2].min() >= thickness / 2 - 1e-6
    assert abs(info["normalized_performance"]) < 0.02 and info["held"] == 0


def test_levels_observation_options_and_time_limits():
    env = gym.make(ENV, folds=2, particle_grid=5, privileged=True)
    obs, _ = env.reset(seed=0)
    names = [n for n, _, _ in env.unwrapped.observation_layout]
    assert "particle_grid" in names and obs.shape == env.observation_space.shape
    sizes = {n: s for n, s, _ in env.unwrapped.observation_layout}
    assert sizes["particle_grid"] == 75 and sizes["cloth_keypoints"] == 27
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert abs(info["normalized_performance"]) < 0.05
    # Two folds: every particle outside the kept quarter pairs with its double mirror.
    assert info["fold_error"] > 0.05
    assert time_limit(2) > time_limit(1) == gym.make(ENV).spec.max_episode_steps
    blind = gym.make(ENV, privileged=False)
    names = [n for n, _, _ in blind.unwrapped.observation_layout]
    assert "cloth_keypoints" in names and "fingertip_forces" not in names
    yaw = gym.make(ENV, wrist_yaw=True)
    assert yaw.action_space.shape[0] == env.action_space.shape[0] + 1


def test_square_synergy_drives_the_hand():
    env = gym.make(ENV, control="synergy:square")
    obs, _ = env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    a[0] = 1.0
    for _ in range(10):
        obs, r, term, trunc, info = env.step(a)
    assert np.isfinite(obs).all() and not info["physics_error"]


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(folds=3), "folds"),
        (dict(folds=True), "folds"),
        (dict(particle_grid=1), "particle_grid"),
        (dict(particle_grid=21), "particle_grid"),
        (dict(wrist=True), "wrist"),
        (dict(hand="one-finger"), "hand"),
    ],
)
def test_bad_arguments_raise(kwargs, needle):
    with pytest.raises(dh.DeltaHandsError, match=needle):
        gym.make(ENV, **kwargs)
