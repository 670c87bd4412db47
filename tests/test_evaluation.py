"""The one evaluator (deltahands.training.evaluation): one episode per held-out seed, each to
its own end, whatever the batch size."""

from __future__ import annotations

import numpy as np
import pytest

from deltahands.training.evaluation import evaluate_config, evaluate_policy

LIMIT = 12


def outcome(seed: int) -> tuple[bool, int]:
    """The known episode of a seed: a success ends it early (after 2 to 6 steps); a failure
    runs to the time limit."""
    return (True, 2 + seed % 5) if seed % 3 == 0 else (False, LIMIT)


class KnownOutcomes:
    """An SB3-style VecEnv (env i starts from seed first + i, same-step autoreset) whose
    episodes end as `outcome` says; after an episode the env starts another one from a seed
    no evaluation asks for."""

    def __init__(self, n: int, first: int):
        self.n, self.first = n, first
        self.seeds = [first + i for i in range(n)]
        self.t = np.zeros(n, int)

    def reset(self):
        self.t[:] = 0
        return np.array(self.seeds, np.float32)[:, None]

    def step(self, actions):
        assert actions.shape == (self.n, 1)
        self.t += 1
        dones, infos = np.zeros(self.n, bool), []
        for i in range(self.n):
            success, length = outcome(self.seeds[i])
            end = self.t[i] >= length
            infos.append({"is_success": bool(success and end), "held": bool(self.t[i] == 1)})
            if end:
                dones[i] = True
                infos[i]["terminal_observation"] = np.zeros(1, np.float32)
                self.seeds[i] += 10_000_000  # the next episode: never one of the held-out seeds
                self.t[i] = 0
        return np.array(self.seeds, np.float32)[:, None], np.ones(self.n), dones, infos

    def close(self):
        pass


def act(obs):
    return np.zeros((obs.shape[0], 1), np.float32)


EXPECTED = float(np.mean([outcome(s)[0] for s in range(1000, 1100)]))


@pytest.mark.parametrize("batch", [1, 7, 64])
def test_the_evaluator_returns_exactly_the_known_rate_for_any_batch_size(batch):
    r = evaluate_policy(act, KnownOutcomes, episodes=100, seed=1000, batch=batch)
    assert r.success_rate == EXPECTED == 0.33
    assert r.seeds == list(range(1000, 1100))
    assert r.lengths == [outcome(s)[1] for s in range(1000, 1100)]
    assert r.returns == [float(outcome(s)[1]) for s in range(1000, 1100)]
    assert r.ever["held"] == [True] * 100


def test_counting_the_first_episodes_to_finish_would_be_biased():
    # What the trainer's old evaluator did: 64 envs, the first 100 episodes to end. Fast
    # successes end and restart before the slow failures finish, so they are over-counted.
    venv = KnownOutcomes(64, 1000)
    venv.reset()
    finals = []
    while len(finals) < 100:
        _, _, dones, infos = venv.step(act(np.zeros((64, 1))))
        finals += [infos[i]["is_success"] for i in np.flatnonzero(dones)]
    assert np.mean(finals[:100]) >= EXPECTED + 0.05  # 0.39 against 0.33


def test_a_real_task_evaluates_the_same_in_batches_of_one_and_seven():
    cfg = {"env_id": "DeltaHands/CapTwist-v0", "env": {"hand": "paper-9", "max_episode_steps": 15}, "num_envs": 7}
    zero = lambda o: np.zeros((o.shape[0], 9), np.float32)
    a = evaluate_config(zero, cfg, episodes=8, seed=3, batch=1)
    b = evaluate_config(zero, cfg, episodes=8, seed=3)
    assert a.seeds == b.seeds == list(range(3, 11))
    assert a.returns == b.returns and a.lengths == b.lengths == [15] * 8
    assert a.metrics == b.metrics


def test_bad_arguments_name_themselves():
    from deltahands.errors import ArgumentError

    with pytest.raises(ArgumentError, match="episodes"):
        evaluate_policy(act, KnownOutcomes, episodes=0)
    with pytest.raises(ArgumentError, match="batch"):
        evaluate_policy(act, KnownOutcomes, episodes=3, batch=0)
    with pytest.raises(ArgumentError, match="seed"):
        evaluate_policy(act, KnownOutcomes, episodes=3, seed=-1)
