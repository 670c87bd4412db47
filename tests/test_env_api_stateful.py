"""A stateful property test of the env API (hypothesis `RuleBasedStateMachine`), over every
env id: random sequences of construction with valid and invalid arguments, resets with and
without seeds and options, steps with valid, out-of-range, wrong-shape, wrong-dtype and
non-finite actions, `get_state` / `set_state`, `render` and `close`, and use after close.

Invariants: only the documented exceptions are raised (`ArgumentError`, `UnknownNameError`,
`ConfigError`, `ClosedEnvironmentError`, Gymnasium's `ResetNeeded` for a step before the
first reset); observations are finite and in the observation space's shape; and after an
error the env behaves as if the bad call never happened (its state bytes are unchanged).

The envs are made with `disable_env_checker=True`: Gymnasium 1.4's `PassiveEnvChecker`
keeps no data when the first `reset` raises, and its first `step` then raises `TypeError`
forever (an upstream bug, docs/environments.md); the machine makes failed first resets on
purpose."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

import deltahands as dh
from deltahands.envs import ENV_IDS

DOCUMENTED = (dh.ArgumentError, dh.UnknownNameError, dh.ConfigError, dh.ClosedEnvironmentError, gym.error.ResetNeeded)

VALID_KWARGS = [
    {},
    {"hand": "paper-12"},
    {"hand": "paper-5"},
    {"control": "fingertips"},
    {"action_mode": "delta"},
    {"max_episode_steps": 7},
    {"render_mode": "rgb_array"},
]
INVALID_KWARGS = [
    {"hand": "paper-7"},
    {"control": "synergy:nope"},
    {"action_mode": "fast"},
    {"bogus": 1},
    {"num_threads": 0},
    {"render_mode": "human-ish"},
    {"task_config": {"nope": 1}},
    {"hand": 3},
]


def _actions(kind, shape, rng):
    if kind == "valid":
        return rng.uniform(-1, 1, shape).astype(np.float32)
    if kind == "out_of_range":  # clipped to the box (documented)
        return rng.uniform(-5, 5, shape)
    if kind == "wrong_shape":
        return np.zeros((shape[0] + 1,), np.float32)
    if kind == "wrong_dtype":
        return np.array(["x"] * shape[0])
    if kind == "nan":
        a = np.zeros(shape, np.float32)
        a[0] = np.nan
        return a
    if kind == "inf":
        return np.full(shape, np.inf)
    if kind == "list":
        return [0.0] * shape[0]
    raise AssertionError(kind)


class EnvMachine(RuleBasedStateMachine):
    env_id = None

    def __init__(self):
        super().__init__()
        self.env = None
        self.closed = False
        self.reset_done = False
        self.saved = None
        self.rng = np.random.default_rng(0)

    def _state(self):
        return self.env.unwrapped.get_state() if self.env is not None and not self.closed and self.reset_done else None

    def _call(self, f, must_fail=False):
        """Run f; a documented exception must leave the env's state as it was."""
        before = self._state()
        try:
            out = f()
        except DOCUMENTED:
            assert self._state() == before, "a failed call changed the env"
            return None
        assert not must_fail, "an invalid call did not raise"
        return out

    @initialize(kwargs=st.sampled_from(VALID_KWARGS))
    def make(self, kwargs):
        self.env = gym.make(self.env_id, disable_env_checker=True, **kwargs)

    @rule(kwargs=st.sampled_from(VALID_KWARGS + INVALID_KWARGS))
    def remake(self, kwargs):
        try:
            env = gym.make(self.env_id, disable_env_checker=True, **kwargs)
        except DOCUMENTED:
            assert kwargs in INVALID_KWARGS, kwargs
            return
        assert kwargs in VALID_KWARGS, kwargs
        if not self.closed:
            self.env.close()
        self.env, self.closed, self.reset_done, self.saved = env, False, False, None

    @rule(
        seed=st.one_of(st.none(), st.integers(0, 2**64 - 1), st.sampled_from([-1, 2**64, 1.5, True])),
        options=st.sampled_from([None, {}, "saved", b"garbage"]),
    )
    def reset(self, seed, options):
        bad_seed = seed is not None and (isinstance(seed, (bool, float)) or not 0 <= seed < 2**64)
        opts = (
            {"state": self.saved}
            if options == "saved" and self.saved is not None
            else ({"state": options} if isinstance(options, bytes) else (options if options != "saved" else None))
        )
        bad = bad_seed or self.closed or (opts is not None and opts.get("state") == b"garbage")
        out = self._call(lambda: self.env.reset(seed=seed, options=opts), must_fail=bad)
        if out is not None:
            obs, info = out
            assert obs.shape == self.env.observation_space.shape and np.isfinite(obs).all()
            assert isinstance(info, dict)
            self.reset_done = True

    @rule(
        kind=st.sampled_from(
            ["valid", "valid", "valid", "out_of_range", "wrong_shape", "wrong_dtype", "nan", "inf", "list"]
        )
    )
    def step(self, kind):
        a = _actions(kind, self.env.action_space.shape, self.rng)
        bad = kind in ("wrong_shape", "wrong_dtype", "nan", "inf") or self.closed or not self.reset_done
        out = self._call(lambda: self.env.step(a), must_fail=bad)
        if out is not None:
            obs, r, term, trunc, info = out
            assert obs.shape == self.env.observation_space.shape and np.isfinite(obs).all()
            assert np.isfinite(r) and isinstance(term, bool) and isinstance(trunc, bool)
            assert not info["physics_error"]
            if term or trunc:
                self._call(lambda: self.env.reset())

    @precondition(lambda self: self.reset_done and not self.closed)
    @rule()
    def save(self):
        self.saved = self.env.unwrapped.get_state()

    @precondition(lambda self: self.saved is not None and not self.closed)
    @rule()
    def restore(self):
        obs = self._call(lambda: self.env.unwrapped.set_state(self.saved))
        assert obs is not None and np.isfinite(obs).all()
        assert self.env.unwrapped.get_state() == self.saved

    @rule()
    def render(self):
        frame = self._call(lambda: self.env.render(), must_fail=self.closed)
        if frame is not None:
            assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8

    @rule()
    def close(self):
        self.env.close()  # closing twice is allowed
        self.closed = True

    @invariant()
    def closed_env_refuses(self):
        if self.closed:
            with pytest.raises(dh.ClosedEnvironmentError):
                self.env.unwrapped.get_state()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_api_state_machine(env_id):
    machine = type(f"Machine_{env_id.split('/')[-1].replace('-', '_')}", (EnvMachine,), {"env_id": env_id})
    machine.TestCase.settings = settings(
        max_examples=12,
        stateful_step_count=15,
        derandomize=True,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    machine.TestCase().runTest()
