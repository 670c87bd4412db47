"""Conformance tests, written once and parametrised over every registered env id."""

import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import deltahands as dh
from deltahands.envs import ENV_IDS

HANDS = ["paper-12", "paper-9", "paper-5"]
CONTROLS = ["actuators", "fingertips", "synergy:circle", "synergy:circle_xy", "synergy:square"]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("hand, control", list(itertools.product(HANDS, CONTROLS)))
def test_gymnasium_check_env(env_id, hand, control):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, hand=hand, control=control)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("mode, wrist", [("delta", False), ("absolute", True)])
def test_check_env_other_modes(env_id, mode, wrist):
    from gymnasium.utils.env_checker import check_env

    # The cloth's and the cable's wrist always translates; their option is the yaw.
    arm = {"wrist_yaw": wrist} if "wrist_yaw" in dh.tasks.get(env_id).arguments else {"wrist": wrist}
    env = gym.make(env_id, action_mode=mode, privileged=False, **arm)
    check_env(env.unwrapped, skip_render_check=True)


def _rollout_vec(env, steps, rng):
    out = []
    obs, _ = env.reset(seed=11)
    out.append(("obs", obs.copy()))
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append(("step", obs.copy(), r.copy(), term.copy(), trunc.copy()))
        if "final_obs" in info:
            fo = np.stack([info["final_obs"][i] for i in np.flatnonzero(info["_final_obs"])])
            out.append(("final", np.flatnonzero(info["_final_obs"]), fo))
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("hand", HANDS)
def test_vector_env_equals_sync_vector_env_of_single_envs(env_id, hand):
    n = 3
    # A short time limit, so that every task ends episodes within the rollout.
    kw = dict(hand=hand, max_episode_steps=25)
    native = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=2, autoreset_mode="same_step", **kw
    )
    assert native.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    sync = SyncVectorEnv([lambda: gym.make(env_id, **kw) for _ in range(n)], autoreset_mode=AutoresetMode.SAME_STEP)
    a = _rollout_vec(native, 60, np.random.default_rng(0))
    b = _rollout_vec(sync, 60, np.random.default_rng(0))
    assert len(a) == len(b)
    finals = 0
    for x, y in zip(a, b, strict=False):
        assert x[0] == y[0]
        for u, v in zip(x[1:], y[1:], strict=False):
            np.testing.assert_array_equal(u, v)
        finals += x[0] == "final"
    assert finals > 0, "the rollout should end some episodes"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_rollout_any_thread_count(env_id):
    def run(threads, seed):
        env = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point", num_threads=threads)
        rng = np.random.default_rng(5)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for _ in range(40):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            trace += [obs, r, term, trunc]
        return trace

    a, b = run(1, 3), run(2, 3)
    for x, y in zip(a, b, strict=False):
        np.testing.assert_array_equal(x, y)
    c = run(1, 4)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c, strict=False))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_returned_observation_is_not_overwritten(env_id):
    env = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    obs0, _ = env.reset(seed=0)
    keep = obs0.copy()
    obs1, *_ = env.step(env.action_space.sample())
    keep1 = obs1.copy()
    env.step(env.action_space.sample())
    np.testing.assert_array_equal(obs0, keep)
    np.testing.assert_array_equal(obs1, keep1)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_bad_input_raises_named_errors_and_env_stays_usable(env_id):
    env = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    shape = env.action_space.shape
    for bad, word in [
        (np.zeros((3, shape[1])), "actions"),
        (np.full(shape, np.nan), "finite"),
        (np.full(shape, np.inf), "finite"),
        (np.full(shape, "a"), "actions"),
        ([[None] * shape[1]] * 2, "actions"),
    ]:
        with pytest.raises(dh.ArgumentError, match=word):
            env.step(bad)
    # Any real float dtype is accepted.
    for dt in (np.float16, np.float32, np.float64):
        env.step(np.zeros(shape, dtype=dt))
    with pytest.raises(dh.ArgumentError, match="num_envs"):
        gym.make_vec(env_id, num_envs=0, vectorization_mode="vector_entry_point")
    with pytest.raises(dh.ArgumentError, match="colour"):
        gym.make(env_id, colour="red")
    with pytest.raises(dh.UnknownNameError, match="paper-9"):
        gym.make(env_id, hand="paper-7")
    with pytest.raises(dh.ArgumentError, match="control"):
        gym.make(env_id, control="joints")
    with pytest.raises(dh.ArgumentError, match="action_mode"):
        gym.make(env_id, action_mode="relative")
    with pytest.raises(dh.ArgumentError, match="num_threads"):
        gym.make(env_id, num_threads=0)
    obs, *_ = env.step(np.zeros(shape))
    assert np.isfinite(obs).all()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("when", ["step", "reset"])
def test_a_rust_panic_is_an_internal_error_and_the_env_refuses_more_calls(env_id, when):
    env = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", num_threads=2)
    env.reset(seed=0)
    env.unwrapped.inject_panic(2)
    call = (lambda: env.step(np.zeros(env.action_space.shape))) if when == "step" else (lambda: env.reset(seed=1))
    with pytest.raises(dh.InternalError, match=rf"^{when}: env 2: injected panic \(test hook\)\. This is a bug") as e:
        call()
    # Both a DeltaHandsError and a RuntimeError, so `except Exception` catches it (pyo3's
    # PanicException is a BaseException).
    assert isinstance(e.value, dh.DeltaHandsError) and isinstance(e.value, RuntimeError)
    for again in (call, lambda: env.unwrapped.get_state(0)):
        with pytest.raises(
            dh.InternalError, match=rf"unusable since an internal error \({when}: env 2: injected panic"
        ):
            again()
    env.close()
    # Other envs are unaffected.
    single = gym.make(env_id)
    single.reset(seed=0)
    single.unwrapped.inject_panic()
    with pytest.raises(dh.InternalError, match=r"^step: env 0: injected panic"):
        single.step(single.action_space.sample())
    fresh = gym.make(env_id)
    obs, _ = fresh.reset(seed=0)
    assert np.isfinite(obs).all()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_failed_reset_changes_nothing_and_step_still_needs_a_reset(env_id):
    env = gym.make(env_id, control="fingertips", disable_env_checker=True)
    # Gymnasium's OrderEnforcing counts a reset that raised as done; the env does not.
    with pytest.raises(dh.ArgumentError, match="state"):
        env.reset(seed=0, options={"state": b"garbage"})
    with pytest.raises(gym.error.ResetNeeded):
        env.step(env.action_space.sample())
    env.reset(seed=0)
    before = env.unwrapped.get_state()
    with pytest.raises(dh.ArgumentError, match="seed"):
        env.reset(seed=2**64)
    with pytest.raises(dh.ArgumentError, match="state"):
        env.reset(seed=5, options={"state": b"garbage"})
    assert env.unwrapped.get_state() == before
    # The batch itself steps a never-reset world without panicking.
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", control="fingertips")
    obs = vec.unwrapped._batch.step(np.zeros((2, vec.unwrapped._batch.act_dim), np.float32))[0]
    assert np.isfinite(obs).all()
    vec.reset(seed=0)
    states = [vec.unwrapped.get_state(i) for i in range(2)]
    with pytest.raises(dh.ArgumentError, match="state"):
        vec.reset(seed=3, options={"state": [states[0], b"garbage"]})
    assert [vec.unwrapped.get_state(i) for i in range(2)] == states


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_physics_error_truncates_one_episode(env_id):
    env = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode="same_step")
    env.reset(seed=0)
    env.unwrapped.inject_fault(1)
    obs, r, term, trunc, info = env.step(np.zeros(env.action_space.shape))
    assert trunc.tolist() == [False, True, False] and not term.any()
    assert r[1] == 0.0
    assert info["final_info"]["physics_error"].tolist() == [False, True, False]
    assert np.isfinite(obs).all() and np.isfinite(info["final_obs"][1]).all()
    obs, r, term, trunc, info = env.step(np.zeros(env.action_space.shape))
    assert not trunc.any()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_single_env_pickles_its_arguments(env_id):
    import pickle

    spec = gym.spec(env_id)
    env = gym.make(env_id, hand=dh.HandSpec.preset("paper-5"))
    assert env.unwrapped.hand.num_actuators == 5
    pickle.dumps(dh.HandSpec.preset("paper-5"))
    assert spec.vector_entry_point


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_single_env_takes_a_positional_config_dict(env_id):
    """RLlib's single-env mode calls the class with its env_config positionally."""
    cls = dh.tasks.get(env_id).classes()[0]
    a, b = cls({"hand": "paper-5", "max_episode_steps": 7}), cls(hand="paper-5", max_episode_steps=7)
    assert a.hand.num_actuators == 5 and a.max_episode_steps == b.max_episode_steps == 7
    assert np.array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])
    assert cls({"hand": "paper-5"}, hand="paper-12").hand.num_actuators == 12  # keywords win
    with pytest.raises(dh.ArgumentError, match="argument `config`"):
        cls("paper-5")
    with pytest.raises(dh.ArgumentError, match="unexpected keyword argument"):
        cls({"hands": "paper-5"})


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_async_vectorization_works(env_id):
    env = gym.make_vec(env_id, num_envs=2, vectorization_mode="async")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    assert obs.shape[0] == 2
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rendering(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)  # includes Gymnasium's render check
    env.reset(seed=0)
    a = env.render()
    assert a.shape == (480, 480, 3) and a.dtype == np.uint8
    # The task's objects are in the picture: the cube (red) and the goal (green
    # wireframe); the cap (red) on the bottle (blue); the cable (red).
    red = (a[..., 0] > 150) & (a[..., 1] < 90) & (a[..., 2] < 90)
    green = (a[..., 1] > 140) & (a[..., 0] < 60) & (a[..., 2] < 100)
    blue = (a[..., 2] > 120) & (a[..., 0] < 90) & (a[..., 1] < 150)
    assert red.sum() > 500
    if "Cube" in env_id:
        assert green.sum() > 20
    elif "Cable" not in env_id:
        assert blue.sum() > 2000
    for _ in range(10):
        env.step(env.action_space.sample())
    assert not np.array_equal(env.render(), a)
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == (480, 480, 3)


@pytest.mark.parametrize(
    "env_id, control",
    [
        ("DeltaHands/CubeReposition-v0", "synergy:circle"),
        ("DeltaHands/CubeReposition-v0", "synergy:circle_xy"),
        ("DeltaHands/CapTwist-v0", "synergy:circle"),
        ("DeltaHands/ClothFold-v0", "synergy:square"),
        ("DeltaHands/CableArrange-v0", "synergy:square"),
    ],
)
def test_delta_mode_synergy_starts_from_the_reset_pose(env_id, control):
    # Delta mode starts from the latent closest to the reset's actuators, so a zero action
    # holds the reset pose (the cube's grasp) instead of jumping to the latent's mid-range.
    env = gym.make_vec(
        env_id, num_envs=8, vectorization_mode="vector_entry_point", control=control, action_mode="delta"
    )
    obs, _ = env.reset(seed=0)
    m = env.unwrapped.hand.num_actuators
    start = obs[:, :m].copy()
    for _ in range(20):
        obs, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not term.any()
    assert np.abs(obs[:, :m] - start).max() < 2e-4
