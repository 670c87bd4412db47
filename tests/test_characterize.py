"""The characterisation CLI runs the simulated experiments and prints paper comparisons."""

import re
import subprocess
import sys

LINE = re.compile(r"^[^:]+: .+$")


def run(*args):
    r = subprocess.run(
        [sys.executable, "-m", "deltahands.cli", "characterize", *args], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert all(LINE.match(line) for line in lines), lines
    return r.stdout


def _value(out, quantity):
    m = re.search(re.escape(quantity) + r": ([0-9.]+) N \(paper ([0-9.]+) N\)", out)
    assert m, quantity
    return float(m.group(1)), float(m.group(2))


def test_forces_within_25_percent_of_the_paper(tmp_path):
    out = run("forces", "--hand", "paper-9", "--plot-dir", str(tmp_path))
    for q in ["normal average", "lateral +X average", "lateral -X average", "lateral +Y average", "lateral -Y average"]:
        sim, paper = _value(out, q)
        assert abs(sim - paper) / paper < 0.25, (q, sim, paper)
    assert (tmp_path / "force_profile.png").stat().st_size > 10_000
    assert (tmp_path / "lateral_vs_distance.png").exists()


def test_workspace_trend_and_kinematics(tmp_path):
    out = run("workspace", "--grid", "3", "--plot-dir", str(tmp_path))
    rho = float(re.search(r"rank correlation of workspace and lateral force: (-?[0-9.]+)", out).group(1))
    assert rho < -0.5
    out = run("kinematics", "--grid", "2")
    assert "not comparable" in out
