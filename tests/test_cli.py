import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "deltahands.cli", *args], capture_output=True, text=True, timeout=120)


def test_workspace_prints_extents_and_plots(tmp_path):
    png = tmp_path / "ws.png"
    r = run("workspace", "--hand", "paper-5", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert "hand workspace along the finger directions: 124.1 mm" in r.stdout
    assert png.stat().st_size > 10_000


def test_workspace_sweep(tmp_path):
    png = tmp_path / "sweep.png"
    r = run("workspace", "--sweep", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("D_b =") == 9
    assert png.exists()


@pytest.mark.parametrize("hand", ["paper-7", "missing.toml"])
def test_workspace_bad_hand_is_a_clean_error(hand):
    r = run("workspace", "--hand", hand)
    assert r.returncode == 2
    assert "error" in r.stderr and "Traceback" not in r.stderr


def test_train_with_the_rllib_backend_needs_its_extra_or_the_backend():
    r = run("train", "--num-env-runners", "2", "--timesteps", "10")
    assert r.returncode != 0 and "--address and --num-env-runners need --backend rllib" in r.stderr
    r = run("train", "--backend", "rllib", "--resume", "runs/x")
    assert r.returncode != 0 and "--resume continues an SB3 run" in r.stderr and "Traceback" not in r.stderr
    try:
        import ray  # noqa: F401

        pytest.skip("ray is installed: tests/test_rllib.py runs the backend")
    except ImportError:
        pass
    r = run("train", "--backend", "rllib", "--timesteps", "10")
    assert r.returncode == 2 and "pip install 'deltahands[rllib]'" in r.stderr and "Traceback" not in r.stderr
