"""Third-party clients use the envs unmodified: Gymnasium's autoreset modes and vector
wrappers, truncation on the last allowed step, SB3 video, the env state API, pickling and
copying, and closed envs."""

import copy
import os
import pickle
import subprocess
import sys

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import deltahands as dh
from deltahands.envs import ENV_IDS

MODES = [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED]


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _same(u, v, what):
    if isinstance(u, np.ndarray) and u.dtype == object:
        assert v.dtype == object and len(u) == len(v), what
        for a, b in zip(u, v, strict=False):
            assert (a is None) == (b is None), what
            if a is not None:
                np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        np.testing.assert_array_equal(u, v, err_msg=what)
        assert np.asarray(u).dtype == np.asarray(v).dtype, (what, np.asarray(u).dtype, np.asarray(v).dtype)


def _rollout(env, mode, steps, seed=11):
    rng = np.random.default_rng(0)
    out = []
    obs, info = env.reset(seed=seed)
    out.append(("reset", obs, info))
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        step = env.step(a)
        out.append(("step",) + step)
        if mode == AutoresetMode.DISABLED:
            done = step[2] | step[3]
            if done.any():
                obs, info = env.reset(options={"reset_mask": done.copy()})
                out.append(("masked reset", obs, info))
    return out


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_native_vector_env_equals_sync_vector_env_in_every_autoreset_mode(env_id, mode):
    n, limit = 3, 6
    native = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        num_threads=2,
        max_episode_steps=limit,
        autoreset_mode=mode,
    )
    assert native.metadata["autoreset_mode"] == mode
    sync = SyncVectorEnv([lambda: gym.make(env_id, max_episode_steps=limit) for _ in range(n)], autoreset_mode=mode)
    a, b = _rollout(native, mode, 40), _rollout(sync, mode, 40)
    assert [x[0] for x in a] == [y[0] for y in b]
    ends = 0
    for k, (x, y) in enumerate(zip(a, b, strict=False)):
        for u, v in zip(x[1:-1], y[1:-1], strict=False):
            _same(u, v, f"{x[0]} {k}")
        fx, fy = _flat(x[-1]), _flat(y[-1])
        assert sorted(fx) == sorted(fy), (k, sorted(fx), sorted(fy))
        for key in fx:
            _same(fx[key], fy[key], f"{x[0]} {k} info {key}")
        if x[0] == "step":
            ends += int((x[3] | x[4]).sum())
    assert ends > 0


def test_a_termination_on_the_last_step_is_also_a_truncation():
    env_id, n, limit = "DeltaHands/CubeReposition-v0", 16, 5
    native = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=limit, autoreset_mode="same_step"
    )
    sync = SyncVectorEnv(
        [lambda: gym.make(env_id, max_episode_steps=limit) for _ in range(n)], autoreset_mode=AutoresetMode.SAME_STEP
    )
    for env in (native, sync):
        env.reset(seed=3)
    rng = np.random.default_rng(1)
    both = 0
    for _ in range(60):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        _, _, t1, tr1, _ = native.step(a)
        _, _, t2, tr2, _ = sync.step(a)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(tr1, tr2)
        both += int((t1 & tr1).sum())
    assert both > 0, "no termination fell on the last step"


def test_gymnasium_vector_observation_wrappers_run_in_next_step_mode():
    from gymnasium.wrappers import vector as vw

    for wrap in (
        vw.NormalizeObservation,
        vw.FlattenObservation,
        lambda e: vw.DtypeObservation(e, np.float64),
        lambda e: vw.TransformObservation(e, lambda o: 2 * o),
    ):
        # A new env for each wrapper: in gymnasium 1.2 a vector wrapper that is garbage
        # collected closes the env it wraps (VectorEnv.__del__, which 1.4 no longer has).
        env = gym.make_vec(
            "DeltaHands/CubeReposition-v0",
            num_envs=4,
            vectorization_mode="vector_entry_point",
            autoreset_mode="NextStep",
        )
        w = wrap(env)
        w.reset(seed=0)
        for _ in range(3):
            obs, *_ = w.step(w.action_space.sample())
        assert np.isfinite(obs).all()
    with pytest.raises(dh.ArgumentError, match="autoreset_mode"):
        gym.make_vec(
            "DeltaHands/CubeReposition-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            autoreset_mode="sometimes",
        )


def test_disabled_mode_refuses_to_step_an_ended_env():
    env = gym.make_vec(
        "DeltaHands/CubeReposition-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.DISABLED,
        max_episode_steps=2,
    )
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))
    _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
    assert (term | trunc).all()
    with pytest.raises(gym.error.ResetNeeded, match="reset_mask"):
        env.step(np.zeros(env.action_space.shape))
    env.reset(options={"reset_mask": np.array([True, True])})
    env.step(np.zeros(env.action_space.shape))


def test_sb3_renders_and_records_video(tmp_path):
    from stable_baselines3.common.vec_env import VecVideoRecorder

    from deltahands.sb3 import make_vec_env

    venv = make_vec_env("DeltaHands/CubeReposition-v0", num_envs=2, seed=0, render_mode="rgb_array")
    venv.reset()
    assert len(venv.get_images()) == 2 and venv.render().shape[-1] == 3
    rec = VecVideoRecorder(
        venv, str(tmp_path), record_video_trigger=lambda s: s == 0, video_length=4, name_prefix="cube"
    )
    rec.reset()
    for _ in range(5):
        rec.step(np.zeros((2, 9), np.float32))
    rec.close()
    videos = [f for f in os.listdir(tmp_path) if f.endswith(".mp4")]
    assert videos and os.path.getsize(tmp_path / videos[0]) > 1000


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("hand", ["paper-12", "paper-9", "paper-5"])
def test_set_state_of_get_state_continues_identically(env_id, hand):
    rng = np.random.default_rng(abs(hash((env_id, hand))) % 2**32)
    # Same-step: a state taken after the step that ends an episode is the next one's first
    # (in next-step mode it is the ended episode's last, and the pending reset is the env's).
    kw = dict(vectorization_mode="vector_entry_point", hand=hand, max_episode_steps=15, autoreset_mode="same_step")
    env = gym.make_vec(env_id, num_envs=2, **kw)
    twin = gym.make_vec(env_id, num_envs=2, **kw)
    env.reset(seed=int(rng.integers(1000)))
    twin.reset(seed=int(rng.integers(1000)))
    for _ in range(int(rng.integers(1, 20))):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
    for i in range(2):
        obs_i = twin.set_state(i, env.get_state(i))
        assert env.unwrapped.elapsed_steps(i) == twin.unwrapped.elapsed_steps(i)
    acts = rng.uniform(-1, 1, (20,) + env.action_space.shape)
    for a in acts:
        x, y = env.step(a), twin.step(a)
        for u, v in zip(x[:4], y[:4], strict=False):
            np.testing.assert_array_equal(u, v)
        fx, fy = _flat(x[4]), _flat(y[4])
        assert sorted(fx) == sorted(fy)
        for k in fx:
            _same(fx[k], fy[k], k)
    assert obs_i.shape == env.single_observation_space.shape


def test_state_into_a_mismatched_env_names_the_difference():
    cube = gym.make("DeltaHands/CubeReposition-v0")
    cube.reset(seed=0)
    s = dh.envs.get_state(cube)
    for other, needle in [
        (gym.make("DeltaHands/CapTwist-v0"), "task `cube`"),
        (gym.make("DeltaHands/CubeReposition-v0", hand="paper-12"), "paper-12"),
        (gym.make("DeltaHands/CubeReposition-v0", task_config={"reward": {"drop": 5.0}}), "reward.drop"),
    ]:
        other.reset(seed=0)
        with pytest.raises(dh.ArgumentError, match=needle):
            other.reset(options={"state": s})
        other.step(other.action_space.sample())  # still usable
    with pytest.raises(dh.ArgumentError, match="state"):
        cube.unwrapped.set_state("not bytes")


def test_the_single_env_takes_a_strided_float32_action_as_its_copy():
    a, b = gym.make("DeltaHands/CubeReposition-v0"), gym.make("DeltaHands/CubeReposition-v0")
    a.reset(seed=2)
    b.reset(seed=2)
    cols = np.random.default_rng(0).uniform(-1, 1, (a.action_space.shape[0], 3)).astype(np.float32)
    strided = cols[:, 1]  # float32 of the right shape, not contiguous
    assert not strided.flags.c_contiguous
    x, y = a.step(strided), b.step(np.ascontiguousarray(strided))
    np.testing.assert_array_equal(x[0], y[0])
    assert x[1:4] == y[1:4]


def _steps_to_end(env):
    """(steps until the episode ends with zero actions, whether it was truncated)."""
    steps = 0
    while True:
        *_, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
        steps += 1
        if term or trunc:
            return steps, bool(trunc)


def test_reset_from_a_state_keeps_the_time_limit_right_under_make():
    # The env's own limit (Rust counts the restored episode's steps); no TimeLimit wrapper.
    env = gym.make("DeltaHands/CapTwist-v0", task_config={"max_episode_steps": 12})
    env.reset(seed=4)
    for _ in range(5):
        env.step(np.zeros(9))
    state = dh.envs.get_state(env)
    env.reset(options={"state": state})
    assert _steps_to_end(env) == (12 - 5, True)
    # Mid-episode, through deltahands.envs.set_state.
    env.reset(seed=4)
    env.step(np.zeros(9))
    dh.envs.set_state(env, state)
    assert _steps_to_end(env) == (12 - 5, True)
    # Mid-episode, through the unwrapped env's own set_state.
    env.reset(seed=4)
    env.step(np.zeros(9))
    env.unwrapped.set_state(state)
    assert _steps_to_end(env) == (12 - 5, True)


def _continues(a, b, steps=12):
    rng = np.random.default_rng(7)
    for _ in range(steps):
        act = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
        x, y = a.step(act), b.step(act)
        for u, v in zip(x[:4], y[:4], strict=False):
            np.testing.assert_array_equal(np.asarray(u), np.asarray(v))


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps, None], ids=["pickle", "cloudpickle", "deepcopy"])
def test_every_env_kind_copies_and_continues_identically(dumps):
    from deltahands.sb3 import make_vec_env

    hand = dh.HandSpec.preset("paper-5")
    envs = [
        gym.make("DeltaHands/ClothFold-v0", hand=hand),
        gym.make_vec(
            "DeltaHands/CapTwist-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            autoreset_mode="NextStep",
            max_episode_steps=4,
        ),
        make_vec_env("DeltaHands/CubeReposition-v0", num_envs=2, seed=1, max_episode_steps=5),
    ]
    for env in envs:
        env.reset() if isinstance(env, dh.sb3.DeltaHandsVecEnv) else env.reset(seed=2)
        for _ in range(3):
            env.step(
                np.zeros(env.action_space.shape, np.float32) + 0.3
                if not isinstance(env, dh.sb3.DeltaHandsVecEnv)
                else np.full((2, 9), 0.3, np.float32)
            )
        twin = copy.deepcopy(env) if dumps is None else pickle.loads(dumps(env))
        if isinstance(env, dh.sb3.DeltaHandsVecEnv):
            rng = np.random.default_rng(0)
            for _ in range(8):
                a = rng.uniform(-1, 1, (2, 9)).astype(np.float32)
                x, y = env.step(a), twin.step(a)
                for u, v in zip(x[:3], y[:3], strict=False):
                    np.testing.assert_array_equal(u, v)
        else:
            _continues(env, twin)


def test_spec_round_trips_with_a_hand_spec():
    spec_hand = dh.HandSpec.preset("paper-12")
    env = gym.make("DeltaHands/CubeReposition-v0", hand=spec_hand)
    assert env.spec.kwargs["hand"] == "paper-12"
    again = gym.make(gym.envs.registration.EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.hand.to_toml() == spec_hand.to_toml()
    custom = dh.HandSpec.from_toml(spec_hand.to_toml().replace('name = "paper-12"', 'name = "mine"'))
    env = gym.make("DeltaHands/CubeReposition-v0", hand=custom)
    assert "[[fingers]]" in env.spec.kwargs["hand"]
    assert gym.make(gym.envs.registration.EnvSpec.from_json(env.spec.to_json())).unwrapped.hand.name == "mine"


def test_a_pickled_env_continues_identically_in_another_process(tmp_path):
    env = gym.make_vec(
        "DeltaHands/ClothFold-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=9
    )
    env.reset(seed=5)
    for _ in range(4):
        env.step(np.full(env.action_space.shape, 0.2, np.float32))
    (tmp_path / "env.pkl").write_bytes(pickle.dumps(env))
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (10,) + env.action_space.shape).astype(np.float32)
    np.save(tmp_path / "acts.npy", acts)
    here = np.concatenate([env.step(a)[0] for a in acts])
    code = (
        "import pickle, sys, numpy as np\n"
        "env = pickle.loads(open(sys.argv[1] + '/env.pkl', 'rb').read())\n"
        "acts = np.load(sys.argv[1] + '/acts.npy')\n"
        "np.save(sys.argv[1] + '/there.npy', np.concatenate([env.step(a)[0] for a in acts]))\n"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, timeout=300)
    np.testing.assert_array_equal(here, np.load(tmp_path / "there.npy"))


def test_every_call_after_close_raises_closed_environment_error():
    from deltahands.sb3 import make_vec_env

    single = gym.make("DeltaHands/CubeReposition-v0")
    vec = gym.make_vec("DeltaHands/CubeReposition-v0", num_envs=2, vectorization_mode="vector_entry_point")
    sb3 = make_vec_env("DeltaHands/CubeReposition-v0", num_envs=2)
    for env in (single, vec, sb3):
        env.reset()
        env.close()
        env.close()  # closing twice is fine
    calls = [
        lambda: single.reset(),
        lambda: single.step(np.zeros(9)),
        lambda: dh.envs.get_state(single),
        lambda: single.unwrapped.task_state(),
        lambda: single.unwrapped.config,
        lambda: vec.reset(),
        lambda: vec.step(np.zeros((2, 9))),
        lambda: vec.get_state(0),
        lambda: vec.render(),
        lambda: sb3.reset(),
        lambda: sb3.step(np.zeros((2, 9), np.float32)),
        lambda: pickle.dumps(vec),
    ]
    for call in calls:
        with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
            call()
    assert isinstance(dh.ClosedEnvironmentError("x"), dh.DeltaHandsError)
