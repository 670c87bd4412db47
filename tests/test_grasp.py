"""dh.grasp: the metric against a linear program, its errors, and the Table I command."""

import json
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import deltahands as dh

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "grasp.md"
R = 0.03


def sphere_grasp(dirs):
    d = np.asarray(dirs, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * R, -d


def lp_force_closure(points, normals, center, rho, mu=0.5, m=8):
    """Force closure by linear programming, independent of qhull: the origin is strictly
    inside the hull of the wrenches iff they span R^6 and some convex combination with
    every weight at least t > 0 sums to zero."""
    from scipy.optimize import linprog

    w = []
    for p, n in zip(points, normals, strict=False):
        a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
        t1 = np.cross(n, a)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        for j in range(m):
            f = n + mu * (np.cos(2 * np.pi * j / m) * t1 + np.sin(2 * np.pi * j / m) * t2)
            w.append(np.r_[f, np.cross(p - center, f) / rho])
    w = np.array(w)
    if np.linalg.matrix_rank(w - w.mean(0), tol=1e-9) < 6:
        return False
    k = len(w)
    # variables: k weights and t; maximise t
    a_eq = np.vstack([np.c_[w.T, np.zeros(6)], np.r_[np.ones(k), 0.0]])
    b_eq = np.r_[np.zeros(6), 1.0]
    a_ub = np.c_[-np.eye(k), np.ones(k)]
    res = linprog(
        np.r_[np.zeros(k), -1.0],
        A_ub=a_ub,
        b_ub=np.zeros(k),
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=[(0, None)] * k + [(None, None)],
    )
    return res.status == 0 and -res.fun > 1e-9


def test_known_cases_and_batches():
    p, n = sphere_grasp([[1, 0, 0], [-1, 0, 0]])
    assert dh.grasp.quality(p, n, [0, 0, 0], R) == (False, 0.0)
    p3, n3 = sphere_grasp([[1, 0, 0], [-0.5, 0.866, 0], [-0.5, -0.866, 0]])
    fc, eps = dh.grasp.quality(p3, n3, [0, 0, 0], R)
    assert fc and eps > 0.01
    # Batched: (B, n, 3) with one centre and rho for all, or one each.
    pb = np.stack([p3, p3[[2, 0, 1]]])
    nb = np.stack([n3, n3[[2, 0, 1]]])
    fcb, epsb = dh.grasp.quality(pb, nb, np.zeros(3), R)
    assert fcb.tolist() == [True, True] and np.allclose(epsb, eps, atol=1e-12)
    fcb2, _ = dh.grasp.quality(pb, nb, np.zeros((2, 3)), np.full(2, R))
    assert fcb2.tolist() == [True, True]


def test_force_closure_agrees_with_a_linear_program():
    rng = np.random.default_rng(3)
    agree = fc_count = 0
    for _ in range(40):
        k = rng.integers(2, 5)
        d = rng.normal(size=(k, 3))
        p, n = sphere_grasp(d)
        c = rng.normal(scale=0.002, size=3)
        fc, eps = dh.grasp.quality(p, n, c, R)
        assert fc == lp_force_closure(p, n, c, R)
        assert (eps > 0) == fc
        agree += 1
        fc_count += fc
    assert agree == 40 and 5 < fc_count < 40


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"points": np.zeros((3, 2))}, "points"),
        ({"normals": np.zeros((4, 3))}, "normals"),
        ({"points": [[0, 0, np.nan]] * 3}, "points"),
        ({"normals": [[0, 0, 2.0]] * 3}, "normals"),
        ({"center": [0, 0]}, "center"),
        ({"center": [0, 0, np.inf]}, "center"),
        ({"rho": -1.0}, "rho"),
        ({"rho": np.nan}, "rho"),
        ({"mu": -0.1}, "mu"),
        ({"mu": np.inf}, "mu"),
        ({"cone_edges": 2}, "cone_edges"),
    ],
)
def test_bad_input_names_the_argument(kwargs, name):
    p, n = sphere_grasp([[1, 0, 0], [-0.5, 0.866, 0], [-0.5, -0.866, 0]])
    args = {"points": p, "normals": n, "center": [0, 0, 0], "rho": R, **kwargs}
    with pytest.raises(dh.ArgumentError, match=f"`{name}`"):
        dh.grasp.quality(**args)


def test_unknown_names_and_bad_settings():
    with pytest.raises(dh.UnknownNameError, match="objects.*013_apple"):
        dh.grasp.evaluate("paper-9", "999_unicorn", samples=10)
    with pytest.raises(dh.UnknownNameError, match="paper-12"):
        dh.grasp.evaluate("paper-13", "013", samples=10)
    with pytest.raises(dh.UnknownNameError, match="synergy"):
        dh.grasp.evaluate("paper-9:synergy:star", "013", samples=10)
    with pytest.raises(dh.ArgumentError, match="`samples`"):
        dh.grasp.evaluate("paper-9", "013", samples=0)
    with pytest.raises(dh.ArgumentError, match="`actuator_range`"):
        dh.grasp.evaluate("paper-9", "013", samples=10, actuator_range=-0.001)
    with pytest.raises(dh.ArgumentError, match="`cone_edges`"):
        dh.grasp.evaluate("paper-9", "013", samples=10, cone_edges=2)


def test_sampled_contacts_reproduce_their_quality():
    d = dh._native.grasp_samples(dh.HandSpec.preset("paper-5"), "056", 0, 0, 160)
    info = dh.grasp.object_info("056")
    checked = 0
    for i in np.flatnonzero(d["contacts"] >= 2)[:30]:
        t = d["touching"][i]
        fc, eps = dh.grasp.quality(d["points"][i][t], d["normals"][i][t], info["center"], info["rho"])
        assert fc == d["force_closure"][i] and eps == pytest.approx(d["epsilon"][i], abs=1e-12)
        checked += 1
    assert checked == 30


def run_cli(*args, env=None):
    r = subprocess.run(
        [sys.executable, "-m", "deltahands.cli", "grasp", "--no-progress", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_cli_table_json_plot_and_thread_invariance(tmp_path):
    common = ["--objects", "013", "010", "--samples", "160", "--seed", "3"]
    out = run_cli(
        *common, "--json", str(tmp_path / "a.json"), "--plot", str(tmp_path / "a.png"), env={"RAYON_NUM_THREADS": "2"}
    )
    assert "| # force closure | paper-5 |" in out and "| 5/9 ratio | force closures |" in out
    assert re.search(r"5/9 force-closure ratio over \d+ objects", out)
    assert re.search(r"wall time: [0-9.]+ s", out)
    assert (tmp_path / "a.png").stat().st_size > 10_000
    run_cli(*common, "--json", str(tmp_path / "b.json"), env={"RAYON_NUM_THREADS": "1"})
    a = json.loads((tmp_path / "a.json").read_text())
    b = json.loads((tmp_path / "b.json").read_text())
    assert a["cells"] == b["cells"] and (a["threads"], b["threads"]) == (2, 1)
    assert len(a["cells"]) == 6 and all(c["samples"] == 160 for c in a["cells"])
    assert any(c["force_closures"] > 0 for c in a["cells"])
    c = run_cli("--objects", "013", "--samples", "160", "--seed", "4", "--hands", "paper-9:synergy:circle")
    assert "paper-9:synergy:circle" in c


def test_cli_rejects_unknown_names():
    r = subprocess.run(
        [sys.executable, "-m", "deltahands.cli", "grasp", "--objects", "nope", "--samples", "10"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "unknown object" in r.stderr


def test_docs_examples_run(capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), {})
    assert "True" in capsys.readouterr().out
