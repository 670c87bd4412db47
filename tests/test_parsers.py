"""Fuzzing the Python config readers: the training config (`deltahands.training.train.load_config`,
`--set` overrides) and the benchmark suites (`deltahands.training.benchmark.load_suite`). On arbitrary
text, mutated shipped files and random overrides they return a config or raise
`ConfigError`, nothing else; a YAML syntax error names its line and column, and a bad value
names its dotted field. (The Rust parsers have their own: crates/deltahands-core/tests/
parser_fuzz.rs for hand TOML, crates/deltahands-sim/tests/config_fuzz.rs for task configs.)"""

import os
import re
from importlib import resources

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import deltahands as dh
from deltahands.training.benchmark import load_suite
from deltahands.training.train import load_config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = resources.files("deltahands.configs").joinpath("cube_reposition.yaml").read_text()
SUITE = open(os.path.join(ROOT, "training", "suites", "smoke.yaml")).read()
FAST = settings(
    max_examples=150, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
SYNTAX = re.compile(r"invalid YAML at line \d+, column \d+: ")


def _read(loader, text, tmp_path):
    p = tmp_path / "doc.yaml"
    p.write_text(text)
    try:
        loader(str(p))
    except dh.ConfigError as e:
        msg = str(e)
        if "invalid YAML" in msg:
            assert SYNTAX.search(msg) or "invalid YAML: " in msg, msg
        return msg
    return None


def _mutate(text, data):
    """One to three edits: delete a span, insert a YAML-significant token, or replace a
    scalar value with another."""
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(text)))
        kind = data.draw(st.sampled_from(["delete", "insert", "value"]))
        if kind == "delete":
            text = text[:i] + text[i + data.draw(st.integers(1, 30)) :]
        elif kind == "insert":
            text = (
                text[:i]
                + data.draw(
                    st.sampled_from(
                        [":", "- ", "[", "]", "{", "}", "\n", "  ", "&a ", "*a", "!!str ", "'", '"', "#", "? ", "---\n"]
                    )
                )
                + text[i:]
            )
        else:
            values = list(re.finditer(r": ([^\n#]+)", text))
            if values:
                m = data.draw(st.sampled_from(values))
                new = data.draw(
                    st.sampled_from(
                        ["-1", "0", "1e999", ".nan", "yes", "null", "[]", "{}", "abc", "2.5", "'7'", "[1, x]"]
                    )
                )
                text = text[: m.start(1)] + new + text[m.end(1) :]
    return text


@pytest.mark.parametrize("loader", [load_config, load_suite], ids=["train-config", "suite"])
@FAST
@given(text=st.text(max_size=200))
def test_arbitrary_text_is_a_config_error(loader, text, tmp_path):
    _read(loader, text, tmp_path)


@pytest.mark.parametrize("loader, doc", [(load_config, SHIPPED), (load_suite, SUITE)], ids=["train-config", "suite"])
@FAST
@given(data=st.data())
def test_mutated_shipped_files_are_config_errors(loader, doc, data, tmp_path):
    _read(loader, _mutate(doc, data), tmp_path)


KEYS = [
    "seed",
    "num_envs",
    "total_timesteps",
    "ppo.n_steps",
    "ppo.batch_size",
    "ppo.gamma",
    "ppo.learning_rate",
    "ppo.nope",
    "eval.every_timesteps",
    "eval.seed",
    "normalize.obs",
    "normalize.clip_obs",
    "checkpoint.every_timesteps",
    "aids.bc.enabled",
    "aids.bc.epochs",
    "aids.curriculum.fraction",
    "aids.demos.noise",
    "aids.nope.x",
    "env.hand",
    "nope",
    "ppo.policy_kwargs",
]
VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@FAST
@given(key=st.sampled_from(KEYS), value=VALUES)
def test_overrides_are_checked_and_name_their_field(key, value):
    try:
        load_config(None, {key: value}, task="cube")
    except dh.ConfigError as e:
        # The message names the override's field (or the part of it that is wrong).
        assert key.split(".")[0] in str(e), (key, value, str(e))


def test_syntax_and_field_errors_say_where(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(SHIPPED.replace("n_steps: 64", "n_steps: [64"))
    with pytest.raises(dh.ConfigError, match=r"invalid YAML at line \d+, column \d+"):
        load_config(str(p))
    p.write_text(SHIPPED.replace("n_steps: 64", "n_steps: -64"))
    with pytest.raises(dh.ConfigError, match=r"ppo\.n_steps: expected an integer in \[1, 100000\], got -64"):
        load_config(str(p))
    p.write_text(SHIPPED.replace("gamma: 0.98", "gama: 0.98"))
    with pytest.raises(dh.ConfigError, match=r"ppo\.gama: unknown key; allowed: .*gamma"):
        load_config(str(p))
    with pytest.raises(dh.ConfigError, match=r"aids\.bc\.epochs: expected an integer >= 0, got 'many'"):
        load_config(None, {"aids.bc.epochs": "many"}, task="cloth")
    with pytest.raises(dh.ConfigError, match=r"override 'seed\.x': seed is 0, not a mapping"):
        load_config(None, {"seed.x": 1})
    s = yaml.safe_load(SUITE)
    s["tasks"][0]["set"]["ppo.n_steps"] = 0
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(s))
    from deltahands.training.benchmark import plan

    with pytest.raises(
        dh.ConfigError,
        match=r"suite 'smoke', task 'cube', action space 'paper-12': ppo\.n_steps: expected an integer in "
        r"\[1, 100000\], got 0",
    ):
        plan(load_suite(str(tmp_path / "s.yaml")), str(tmp_path / "out"))
    for t in ("cube", "cap", "cloth"):  # the shipped configs pass
        load_config(None, task=t)
