"""Workspace figures: the fingertip workspaces of a hand, and the paper's Fig. 9 sweep
of one finger's workspace over base radius and link length."""

from __future__ import annotations

import itertools

import numpy as np

from ._native import HandSpec
from .kinematics import delta_fk

SWEEP_BASE_RADII = (0.015, 0.020, 0.025)
SWEEP_LINK_LENGTHS = (0.035, 0.045, 0.055)


def hand_extents(hand: HandSpec, resolution: int = 41) -> dict:
    """Extents of the sampled workspace in mm: per finger (x, y, z sizes in the finger
    frame), the whole
    hand along the world axes, and along each finger's layout direction."""
    ws = hand.workspace(resolution)
    origins, rotations = hand.finger_frames()
    # Per-finger sizes in each finger's own frame (x, y as in the kinematics).
    local = np.einsum("kji,kpj->kpi", rotations, ws["points"] - origins[:, None, :])
    return {
        "finger": (local.max(1) - local.min(1)) * 1e3,
        "hand": (ws["hand_max"] - ws["hand_min"]) * 1e3,
        "directions": ws["direction_extents"] * 1e3,
        "workspace": ws,
    }


def finger_workspace(base_radius, link_length, ee_radius=0.006, stroke=0.020, resolution=21):
    """Platform positions of one finger over its actuation grid, (r^3, 3) m."""
    g = np.linspace(0.0, stroke, resolution)
    a = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return delta_fk(a, base_radius, ee_radius, link_length, stroke)


def sweep_extents(resolution: int = 41):
    """(D_b, D_l, size_xyz_mm) for the paper's 3 x 3 design sweep."""
    rows = []
    for db, dl in itertools.product(SWEEP_BASE_RADII, SWEEP_LINK_LENGTHS):
        p = finger_workspace(db, dl, resolution=resolution)
        rows.append((db, dl, (p.max(0) - p.min(0)) * 1e3))
    return rows


def plot_hand(hand: HandSpec, path, resolution: int = 15):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ws = hand.workspace(resolution)
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 5))
    origins, _ = hand.finger_frames()
    for k, pts in enumerate(ws["points"]):
        mm = pts * 1e3
        top.scatter(mm[:, 0], mm[:, 1], s=2, alpha=0.35, label=f"finger {k}")
        side.scatter(mm[:, 0], mm[:, 2], s=2, alpha=0.35)
        top.plot(origins[k, 0] * 1e3, origins[k, 1] * 1e3, "k+", ms=10)
    top.plot(0, 0, "kx", ms=8)
    top.set(xlabel="x (mm)", ylabel="y (mm)", title=f"{hand.name}: top view (hand frame)", aspect="equal")
    side.set(xlabel="x (mm)", ylabel="z along the fingers (mm)", title="side view")
    top.legend(markerscale=5, fontsize=8)
    ext = ws["direction_extents"] * 1e3
    fig.suptitle(
        f"{hand.name}: {hand.num_fingers} fingers, {hand.num_actuators} actuators; "
        f"extent along finger directions {ext.max():.1f} mm, z {1e3 * (ws['hand_max'][2] - ws['hand_min'][2]):.1f} mm"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweep(path, resolution: int = 13):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 8))
    for col, db in enumerate(SWEEP_BASE_RADII):
        for dl in SWEEP_LINK_LENGTHS:
            mm = finger_workspace(db, dl, resolution=resolution) * 1e3
            axes[0, col].scatter(mm[:, 0], mm[:, 1], s=1, alpha=0.3, label=f"D_l = {dl * 1e3:.0f} mm")
            axes[1, col].scatter(mm[:, 0], mm[:, 2], s=1, alpha=0.3)
        axes[0, col].set(title=f"D_b = {db * 1e3:.0f} mm: top", xlabel="x (mm)", ylabel="y (mm)", aspect="equal")
        axes[1, col].set(title="side", xlabel="x (mm)", ylabel="z (mm)")
        axes[0, col].legend(markerscale=8, fontsize=8)
    fig.suptitle("One finger's workspace over base radius and link length (paper Fig. 9, workspace half)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
