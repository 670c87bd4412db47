"""The task registry (`deltahands.tasks`): one entry per task that everything reads, task
configs settable from Python, defaults written once in Rust, layouts checked against their
writers, and what registering a new task takes."""

import ast
import os

import gymnasium as gym
import numpy as np
import pytest

import deltahands as dh
from deltahands import _native, tasks
from deltahands.envs import ENV_IDS
from deltahands.envs._base import DeltaHandsEnv, DeltaHandsVectorEnv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAMES = [e.name for e in tasks.entries()]


def test_the_registry_is_what_gymnasium_and_rust_know():
    assert [e.id for e in tasks.entries()] == ENV_IDS
    assert [t["name"] for t in _native.tasks()] == NAMES
    for e in tasks.entries():
        assert e.id in gym.registry
        single, vector = e.classes()
        assert single.TASK is e and vector.TASK is e
        assert tasks.get(e.id) is e and tasks.get(e.env_name) is e
    with pytest.raises(dh.UnknownNameError, match="cube"):
        tasks.get("fold")


@pytest.mark.parametrize("name", NAMES)
def test_default_config_round_trips_through_task_config(name):
    d = tasks.default_config(name)
    env = gym.make(tasks.get(name).id, task_config=d, max_episode_steps=10)
    cfg = env.unwrapped.config
    # The env's own limit is the level's default (None in the config); all else is d.
    assert env.unwrapped.max_episode_steps == tasks.get(name).time_limit() and d.pop("max_episode_steps") is None
    assert cfg.pop("max_episode_steps") is None
    assert cfg == d
    # The vector env's limit is the same: the ids are registered without one.
    venv = gym.make_vec(
        tasks.get(name).id, num_envs=1, vectorization_mode="vector_entry_point", task_config=tasks.default_config(name)
    )
    cfg = venv.unwrapped.config
    assert gym.spec(tasks.get(name).id).max_episode_steps is None
    assert cfg.pop("max_episode_steps") is None
    assert (
        venv.unwrapped.max_episode_steps
        == gym.make(tasks.get(name).id).spec.max_episode_steps
        == tasks.get(name).time_limit()
    )
    assert cfg == d
    env.reset(seed=0)
    env.step(env.action_space.sample())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "bad, field",
    [
        ({"rewards": {"fold": 1.0}}, "rewards"),
        ({"reward": {"nope": 1.0}}, "reward.nope"),
        ({"control_dt": "fast"}, "control_dt"),
        ({"control_dt": 0.001}, "control_dt"),
        ({"action_penalty": float("nan")}, "action_penalty"),
        ({"physics": {"tip_mass": -1.0}}, "physics.tip_mass"),
        ({"physics": {"schedule": {"solver_iterations": 0}}}, "physics.schedule.solver_iterations"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
    ],
)
def test_invalid_task_config_fields_raise_config_error_naming_them(name, bad, field):
    with pytest.raises(dh.ConfigError, match=field.replace(".", r"\.")):
        tasks.resolve_config(name, task_config=bad)
    if field != "max_episode_steps":  # make_vec passes that one as an argument
        with pytest.raises(dh.ConfigError, match=field.replace(".", r"\.")):
            gym.make_vec(tasks.get(name).id, num_envs=1, vectorization_mode="vector_entry_point", task_config=bad)


@pytest.mark.parametrize(
    "name, bad, field",
    [
        ("cube", {"size": [0.03, 0.02]}, "size"),
        ("cube", {"start": "floor"}, "start"),
        ("cap", {"static_torque": [-1.0, 0.01]}, "static_torque"),
        ("cap", {"cap": {"radius": "wide"}}, "cap.radius"),
        ("cloth", {"side": [0.3, 0.1]}, "side"),
        ("cloth", {"cloth": {"n": 7}}, "cloth.n"),
        ("cloth", {"cloth": {"side": 0.1}}, "cloth.side"),  # drawn per episode from `side`
    ],
)
def test_task_specific_fields_are_checked(name, bad, field):
    with pytest.raises(dh.ConfigError, match=field.replace(".", r"\.")):
        tasks.resolve_config(name, task_config=bad)


def test_task_config_changes_the_task_and_arguments_meet_it():
    zero = {"reward": {k: 0.0 for k in tasks.default_config("cube")["reward"]}, "action_penalty": 0.0}
    env = gym.make_vec(
        "DeltaHands/CubeReposition-v0", num_envs=4, vectorization_mode="vector_entry_point", task_config=zero
    )
    env.reset(seed=0)
    for _ in range(5):
        _, r, *_ = env.step(env.action_space.sample())
        assert np.all(r == 0.0)
    # An env argument wins over the same field in task_config.
    both = gym.make("DeltaHands/CubeReposition-v0", wrist=True, task_config={"wrist": False, "hold_steps": 7})
    assert both.unwrapped.config["wrist"] is True and both.unwrapped.config["hold_steps"] == 7
    # Env arguments are converted as arguments: a bad one is an ArgumentError.
    with pytest.raises(dh.ArgumentError, match="wrist"):
        gym.make("DeltaHands/CubeReposition-v0", wrist="yes")
    with pytest.raises(dh.ArgumentError, match="task_config"):
        gym.make("DeltaHands/CubeReposition-v0", task_config=[("wrist", True)])
    # The cloth config of the YAML route: env.task_config goes through make_vec.
    v = gym.make_vec(
        "DeltaHands/ClothFold-v0",
        num_envs=1,
        vectorization_mode="vector_entry_point",
        task_config={"side": [0.09, 0.09]},
    )
    v.reset(seed=3)
    assert v.unwrapped.task_state(0)["side"] == 0.09


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("privileged", [True, False])
def test_observation_layout_matches_its_writer(env_id, privileged):
    env = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", privileged=privileged)
    marks = env.unwrapped._batch.marker_observation()
    i = 0
    for k, (name, size, _) in enumerate(env.unwrapped.observation_layout):
        assert np.all(marks[i : i + size] == k + 1), (name, marks[i : i + size])
        i += size
    assert i == env.single_observation_space.shape[0]


def _doc_value(v):
    return f'"{v}"' if isinstance(v, str) else repr(v)


@pytest.mark.parametrize("name", NAMES)
def test_docstrings_state_the_rust_defaults(name):
    e = tasks.get(name)
    doc = e.classes()[0].__doc__
    for k, v in e.defaults().items():
        assert f"`{k}` (default `{_doc_value(v)}`" in doc, (k, v)


def test_every_native_name_is_stubbed():
    tree = ast.parse(open(os.path.join(ROOT, "python", "deltahands", "_native.pyi")).read())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
        if isinstance(node, ast.ClassDef):
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
    public = {n for n in dir(_native) if not n.startswith("_")} | {"__version__"}
    assert public <= top, sorted(public - top)
    for cls, names in members.items():
        have = {n for n in dir(getattr(_native, cls)) if not n.startswith("_")}
        assert have <= names, (cls, sorted(have - names))
        assert names <= have | {"__init__"}, (cls, sorted(names - have))


# -- A new task is one entry -----------------------------------------------------------

FAKE = tasks.TaskEntry(
    name="fakecube",
    id="DeltaHands/FakeCube-v0",
    module=__name__,
    single="FakeEnv",
    vector="FakeVectorEnv",
    arguments=("wrist", "start"),
    train_config="cube_reposition.yaml",
    metrics=lambda infos: {"fake_metric": float(np.mean([i["goal_distance"] for i in infos]))},
    curve=tasks.Curve("fake_metric", "fake", "final fake metric (mm)", 1e3, "mm", 1),
    summary=lambda m: {"fake": m["fake_metric"]},
    describe=lambda s: f"fake: {s['fake']:.3f}",
    native="cube",
)


class FakeEnv(DeltaHandsEnv):
    TASK = FAKE


class FakeVectorEnv(DeltaHandsVectorEnv):
    TASK = FAKE


@pytest.fixture
def fake():
    tasks.register(FAKE)
    yield FAKE
    tasks.unregister(FAKE.name)


def test_a_registered_fake_task_reaches_every_reader(fake):
    from deltahands import cli
    from deltahands.training import artifacts, benchmark, evaluation, report, train

    env = gym.make(fake.id)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert "fakecube" in tasks.names() and fake.id in gym.registry
    cfg = train.load_config(task="fakecube", overrides={"env_id": fake.id, "num_envs": 2})
    label, scale, fn = artifacts.task_metrics(fake.id)
    assert (label, scale) == ("final fake metric (mm)", 1e3)
    r = evaluation.evaluate_config(lambda o: np.zeros((o.shape[0], 9), np.float32), cfg, 2, 5)
    s, d = r.success_rate, r.curve_value
    assert 0.0 <= s <= 1.0 and d > 0.0
    parser = cli.build_parser()
    assert parser.parse_args(["train", "--task", "fakecube"]).task == "fakecube"
    assert report._curve("fake_metric")[:3] == ("fake", 1e3, "mm")
    t = {"task": "fakecube"}
    benchmark._fill_from_registry(t)
    assert t == {"task": "fakecube", "name": "FakeCube", "env_id": fake.id}
    assert benchmark.random_action_measure(fake.id, {}, samples=2, sequence=1, hold_steps=1)["available"] is False


def test_a_level_has_its_own_time_limit_with_one_owner():
    # The limit is the env's own (Rust's): the level its arguments choose, with no TimeLimit
    # wrapper from gymnasium.make and nothing for the trainer to patch.
    env = gym.make("DeltaHands/ClothFold-v0", folds=2)
    assert (
        env.spec.max_episode_steps == env.unwrapped.max_episode_steps == tasks.get("cloth").time_limit(folds=2) == 249
    )
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(env))
    venv = gym.make_vec("DeltaHands/CapTwist-v0", num_envs=2, vectorization_mode="vector_entry_point", target_turns=1.0)
    assert venv.unwrapped.max_episode_steps == tasks.get("cap").time_limit(target_turns=1.0) == 855
    # The env argument sets it, in both kinds of env.
    own = gym.make_vec(
        "DeltaHands/ClothFold-v0", num_envs=2, vectorization_mode="vector_entry_point", folds=2, max_episode_steps=300
    )
    assert own.unwrapped.max_episode_steps == 300
    assert gym.make("DeltaHands/ClothFold-v0", task_config={"max_episode_steps": 300}).spec.max_episode_steps == 300
    # gymnasium.make's own max_episode_steps adds Gymnasium's TimeLimit above the env's.
    short = gym.make("DeltaHands/ClothFold-v0", max_episode_steps=40)
    assert short.spec.max_episode_steps == 40 and short.unwrapped.max_episode_steps == 125


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env
