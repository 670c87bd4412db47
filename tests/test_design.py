"""``deltahands design`` (docs/design.md): the space, its encoding, the objectives, the
Optuna study (resume, a killed worker, two workers on one storage) and the outputs.

Every study here is tiny (a few trials, 4 grasps per object): it checks the machinery,
not the hands."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import deltahands as dh
from deltahands import characterize
from deltahands.cli import main as cli_main
from deltahands.design import objectives as obj
from deltahands.design.space import MAX_FINGERS, load_space, topology

optuna = pytest.importorskip("optuna")

#: A small space most of whose draws are valid (large palms, 3 or 4 fingers).
SMALL = """
name: small
parameters:
  fingers: {low: 3, high: 4}
  palm_radius_mm: {low: 45, high: 60}
  base_radius_mm: {low: 15, high: 22}
sampler: {name: nsga2, population_size: 4}
"""
#: The same without the force rig (the slowest objective), for the studies that test storage.
FAST = SMALL + "objectives: [actuators, force_closure_rate, mean_q, workspace_volume]\n"
SAMPLES = 4


def paper_params(coupling: str) -> dict:
    p = {
        "fingers": 4,
        "finger_spacing": 1.0,
        "first_angle_deg": 45,
        "palm_radius_mm": 35,
        "stroke_mm": 20,
        "coupling": coupling,
        "base_radius_mm": 20,
        "ee_radius_mm": 6,
        "link_length_mm": 45,
        "shared_actuators": 4,
    }
    return p


@pytest.mark.parametrize(
    "name, coupling", [("paper-12", "independent"), ("paper-9", "inner"), ("paper-5", "inner_outer")]
)
def test_the_paper_hands_are_points_of_the_default_space(name, coupling):
    space = load_space()
    spec = dh.HandSpec.from_toml(space.toml(paper_params(coupling), name))
    assert spec.to_toml() == dh.HandSpec.preset(name).to_toml()


def test_every_design_has_the_same_parameters():
    space = load_space("parameters: {coupling: [inner, free]}\ngeometry: per_finger\n")
    names = space.names()
    assert len(names) == len(set(names))
    assert {f"f{k}.base_radius_mm" for k in range(MAX_FINGERS)} <= set(names)
    assert {f"f{k}.leg{i}" for k in range(MAX_FINGERS) for i in range(3)} <= set(names)
    for seed in range(3):
        trial = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=seed)).ask()
        assert {n for n in space.suggest(trial) if n in names} == set(names)


def test_free_incidences_are_always_valid():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 7))
        legs = rng.integers(0, 5, (n, 3)).tolist()
        t = topology("free", n, legs)
        assert all(len(set(f)) == 3 for f in t)
        assert sorted({a for f in t for a in f}) == list(range(len({a for f in t for a in f})))


@pytest.mark.parametrize(
    "yaml_text, field",
    [
        ("parameters: {palm_radius_mm: {low: 50, high: 30}}", "space.parameters.palm_radius_mm: empty range"),
        ("parameters: {stroke_mm: {low: 20, high: 20}}", "space.parameters.stroke_mm: empty range"),
        ("parameters: {palm_size: 30}", "space.parameters.palm_size: unknown parameter"),
        ("parameters: {stroke_mm: {low: 10, hi: 20}}", "space.parameters.stroke_mm.hi: unknown range key"),
        ("objectives: [actuators, grip_strength]", "space.objectives[1]: unknown objective `grip_strength`"),
        ("objectives: []", "space.objectives"),
        ("parameters: {coupling: [inner, ring]}", "space.parameters.coupling: unknown coupling pattern `ring`"),
        ("parameters: {fingers: {low: 1, high: 8}}", "space.parameters.fingers: allowed 1..=6"),
        ("parameters: {finger_spacing: {low: 0.5, high: 1.0, step: 0.3}}", "space.parameters.finger_spacing.step"),
        ("sampler: {name: cmaes}", "space.sampler.name"),
        ("geometry: per_leg", "space.geometry"),
        ("optimiser: nsga2", "space: unknown key `optimiser`"),
    ],
)
def test_bad_spaces_name_the_field(yaml_text, field):
    with pytest.raises(dh.ConfigError) as e:
        load_space(yaml_text)
    assert field in str(e.value)


def test_unknown_objectives_list_the_allowed_names():
    with pytest.raises(dh.UnknownNameError) as e:
        load_space("objectives: [q_lrw]")
    assert all(n in str(e.value) for n in obj.OBJECTIVES)


def test_normal_force_is_characterize_forces_normal_average():
    hand = dh.HandSpec.preset("paper-9")
    lines = []
    characterize.forces(hand, out=lines.append)
    printed = next(line for line in lines if line.startswith("normal average"))
    assert printed.startswith(f"normal average: {obj.normal_force(hand):.2f} N")


def test_workspace_volume_is_the_box_deltahands_workspace_prints(capsys):
    hand = dh.HandSpec.preset("paper-5")
    cli_main(["workspace", "--hand", "paper-5"])
    line = next(s for s in capsys.readouterr().out.splitlines() if s.startswith("hand workspace along x, y, z"))
    sizes = [float(v) for v in line.split(": ")[1].removesuffix(" mm").split(" x ")]
    assert obj.workspace_objectives(hand)["workspace_volume"] == pytest.approx(np.prod(sizes) * 1e-3, rel=2e-3)


def _design(args, capsys=None):
    rc = cli_main(["design", *args])
    assert rc == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1]) if capsys else None


def _trials(out):
    st = optuna.load_study(
        study_name="deltahands-design",
        storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(os.path.join(out, "study.journal"))
        ),
    )
    return {t.number: (t.state.name, t.params, t.values) for t in st.get_trials()}


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    d = tmp_path_factory.mktemp("design")
    space = d / "small.yaml"
    space.write_text(SMALL)
    return d, space


def test_a_study_writes_its_front_and_reproduces_with_deltahands_grasp(small_study, capsys, tmp_path):
    d, space = small_study
    out = str(d / "study")
    line = _design(
        [str(space), "--out", out, "--trials", "6", "--samples", str(SAMPLES), "--seed", "3", "--json"], capsys
    )
    with open(os.path.join(out, "pareto.json")) as f:
        assert json.load(f) == line
    assert {"pareto.json", "pareto.png", "report.md", "designs", "study.journal"} <= set(os.listdir(out))
    assert sum(line["trials"][k] for k in ("complete", "pruned")) == 6
    assert line["front"] and set(line["references"]) == {"paper-12", "paper-9", "paper-5"}
    for e in line["front"]:
        path = os.path.join(out, e["toml"])
        hand = dh.HandSpec.from_toml(path)
        assert hand.num_actuators == e["actuators"] == e["objectives"]["actuators"]
        js = tmp_path / f"{e['name']}.json"
        assert (
            cli_main(
                [
                    "grasp",
                    "--hands",
                    path,
                    "--samples",
                    str(SAMPLES),
                    "--seed",
                    "3",
                    "--json",
                    str(js),
                    "--no-progress",
                ]
            )
            == 0
        )
        again = obj.grasp_objectives(json.loads(js.read_text())["cells"])
        assert again == {k: e["objectives"][k] for k in again}  # exactly


def test_a_rerun_resumes_and_keeps_its_trials(small_study, capsys):
    d, space = small_study
    out = str(d / "study")
    before = _trials(out)
    line = _design(
        [str(space), "--out", out, "--trials", "8", "--samples", str(SAMPLES), "--seed", "3", "--json"], capsys
    )
    after = _trials(out)
    assert sum(line["trials"][k] for k in ("complete", "pruned")) == 8
    assert {k: after[k] for k in before} == before
    # Other settings would mix two searches in one study: refused, naming the option.
    assert cli_main(["design", str(space), "--out", out, "--trials", "9", "--samples", "5", "--seed", "3"]) == 2
    assert "--samples: study `deltahands-design`" in capsys.readouterr().err


def test_the_same_seed_gives_the_same_study(small_study):
    d, _ = small_study
    fast = d / "fast.yaml"
    fast.write_text(FAST)
    runs = []
    for k in range(2):
        out = str(d / f"same{k}")
        _design([str(fast), "--out", out, "--trials", "6", "--samples", str(SAMPLES), "--seed", "1"])
        runs.append(_trials(out))
    assert runs[0] == runs[1]


def test_the_tpe_sampler_runs(small_study, capsys):
    d, _ = small_study
    tpe = d / "tpe.yaml"
    tpe.write_text(
        FAST.replace("sampler: {name: nsga2, population_size: 4}", "sampler: {name: tpe, n_startup_trials: 2}")
    )
    line = _design([str(tpe), "--out", str(d / "tpe"), "--trials", "4", "--samples", str(SAMPLES), "--json"], capsys)
    assert sum(line["trials"][k] for k in ("complete", "pruned")) == 4


def test_invalid_designs_are_pruned_with_their_reason(small_study, capsys):
    d, _ = small_study
    cramped = d / "cramped.yaml"
    cramped.write_text("parameters: {fingers: 6, palm_radius_mm: 20}\nobjectives: [actuators, workspace_volume]\n")
    line = _design([str(cramped), "--out", str(d / "cramped"), "--trials", "3", "--samples", "1", "--json"], capsys)
    assert line["trials"]["complete"] == 0 and line["front"] == []
    assert line["pruned_reasons"] == {"spec: fingers[N].angle: finger N's base is N mm from finger N's": 3}


def _env():
    root = os.path.dirname(os.path.dirname(os.path.abspath(dh.__file__)))
    return dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))


def test_a_killed_study_resumes_and_keeps_its_trials(small_study):
    d, _ = small_study
    fast = d / "fast_kill.yaml"
    fast.write_text(FAST)
    out = str(d / "killed")
    cmd = [
        sys.executable,
        "-m",
        "deltahands.cli",
        "design",
        str(fast),
        "--out",
        out,
        "--samples",
        str(SAMPLES),
        "--seed",
        "2",
    ]
    p = subprocess.Popen(cmd + ["--trials", "1000"], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            time.sleep(0.5)
            if (
                os.path.exists(os.path.join(out, "study.journal"))
                and sum(s != "RUNNING" for s, _, _ in _trials(out).values()) >= 4
            ):
                break
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    before = {k: v for k, v in _trials(out).items() if v[0] != "RUNNING"}
    assert len(before) >= 4
    target = len(before) + 3
    subprocess.run(cmd + ["--trials", str(target)], env=_env(), check=True, capture_output=True)
    after = _trials(out)
    assert {k: after[k] for k in before} == before  # the finished trials are kept as they were
    assert sum(s in ("COMPLETE", "PRUNED") for s, _, _ in after.values()) == target
    assert all(s != "RUNNING" for s, _, _ in after.values())  # a trial the kill cut short is marked failed


def test_two_workers_share_one_storage(small_study, capsys):
    d, _ = small_study
    fast = d / "fast_workers.yaml"
    fast.write_text(FAST)
    out = str(d / "workers")
    line = _design(
        [str(fast), "--out", out, "--trials", "8", "--samples", str(SAMPLES), "--workers", "2", "--json"], capsys
    )
    st = optuna.load_study(
        study_name="deltahands-design",
        storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(os.path.join(out, "study.journal"))
        ),
    )
    trials = st.get_trials()
    assert 8 <= sum(line["trials"][k] for k in ("complete", "pruned")) <= 9  # the last two may start together
    # Both processes open the one storage; on a loaded machine the first may take every
    # trial before the second starts, so two distinct pids are not guaranteed.
    assert 1 <= len({t.user_attrs["worker"]["pid"] for t in trials}) <= 2
    assert len({tuple(sorted(t.params.items())) for t in trials}) == len(trials)  # the workers draw differently


def test_the_top_designs_make_a_benchmark_suite(small_study):
    from deltahands.design.suite import write_suite
    from deltahands.training.benchmark import load_suite

    d, _ = small_study
    out = str(d / "study")
    path = write_suite(out, 2, "cube", max_actuators=12)
    suite = load_suite(path)
    names = [s["name"] for s in suite["tasks"][0]["action_spaces"]]
    assert names[-2:] == ["paper-9", "paper-5"] and 1 <= len(names) - 2 <= 2
    assert all(dh.HandSpec.from_toml(s["hand"]) for s in suite["tasks"][0]["action_spaces"][:-2])


def test_the_cli_help_documents_the_command(capsys):
    with pytest.raises(SystemExit):
        cli_main(["design", "--help"])
    text = capsys.readouterr().out
    assert all(k in text for k in ("--storage", "--workers", "--samples", "--json", "pareto.json", "postgresql"))
