"""The paper's characterisation experiments (section IV) run in simulation.

Each function prints lines ``<quantity>: <simulated> <unit> (paper <value> <unit>)`` and,
with ``plot_dir``, saves PNG figures. The physics lives in ``deltahands-sim``
(``experiments.rs``); this module only runs it over the paper's grids and formats it.
"""

from __future__ import annotations

import itertools
import os

import numpy as np

from . import _native
from ._native import HandSpec

PAPER_NORMAL = 5.32
PAPER_NORMAL_PEAK = 20.0
PAPER_LATERAL = {"+X": 0.61, "-X": 0.59, "+Y": 0.76, "-Y": 0.67}
PAPER_BUCKLING = [1.49, 2.34, 2.21, 1.92]
PAPER_KIN_POS_MM = (0.73, 0.77, 0.43)
PAPER_KIN_ROT_DEG = (3.36, 2.28, 3.97)
SWEEP_DB = (0.015, 0.020, 0.025)
SWEEP_DL = (0.035, 0.045, 0.055)


def _geometry(hand: HandSpec, finger: int = 0):
    g = hand.geometry(finger)
    return g["base_radius"], g["ee_radius"], g["link_length"], g["stroke"]


def _line(quantity, value, unit, paper=None, paper_unit=None):
    s = f"{quantity}: {value} {unit}".rstrip()
    if paper is not None:
        tail = f"{paper} {paper_unit if paper_unit is not None else unit}".strip()
        s += f" (paper {tail})"
    return s


def _inner(actuation, stroke):
    lo, hi = 0.1 * stroke, 0.7 * stroke
    return np.all((actuation > lo) & (actuation < hi), axis=1)


def forces(hand: HandSpec, plot_dir=None, grid: int = 5, out=print) -> dict:
    """Force profile, centre-to-boundary trend, buckling and force against distance."""
    geo = _geometry(hand)
    prof = _native.force_profile(*geo, grid=grid)
    names = prof["directions"]
    res = {"profile": prof}
    n_points = grid**3
    out(_line("grid points", n_points, "", None))
    out(_line("pushes limited by the stroke", f"{int(prof['stroke_limited'].sum())} of {len(prof['force'])}", ""))
    inner = _inner(prof["actuation"], geo[3])
    for d, name in enumerate(names):
        sel = prof["direction"] == d
        f = prof["force"][sel]
        label = "normal" if name == "normal" else f"lateral {name}"
        paper = PAPER_NORMAL if name == "normal" else PAPER_LATERAL[name]
        out(_line(f"{label} average", f"{f.mean():.2f}", "N", f"{paper:.2f}"))
        if name == "normal":
            out(_line("normal peak", f"{f.max():.2f}", "N", f"{PAPER_NORMAL_PEAK:.0f}"))
        c, b = f[inner[sel]].mean(), f[~inner[sel]].mean()
        out(_line(f"{label} centre-to-boundary ratio", f"{c / b:.2f}", "", "> 1 (centre stronger)", ""))
    pts, fb = _native.buckling(*geo)
    res["buckling"] = (pts, fb)
    for i, (p, f) in enumerate(zip(pts, fb, strict=False)):
        out(
            _line(
                f"buckling force, point {i + 1} (y = {p[1] * 1e3:+.1f} mm)", f"{f:.2f}", "N", f"{PAPER_BUCKLING[i]:.2f}"
            )
        )
    dist = np.arange(1, 7) * 0.0025
    lat = {}
    limit = 2.6  # the buckling constant of the default compliance, N
    for db in SWEEP_DB:
        f = _native.lateral_vs_distance(db, geo[1], geo[2], geo[3], list(dist))
        lat[db] = f
        out(
            _line(
                f"lateral force at 5 / 10 / 15 mm, D_b = {db * 1e3:.0f} mm",
                " / ".join(f"{v:.2f}" for v in f[1::2]),
                "N",
                "linear, slope grows with D_b",
                "",
            )
        )
        below = f < 0.9 * limit
        if below.sum() >= 2:
            slope, r2 = _fit(dist[below] * 1e3, f[below])
            out(
                _line(
                    f"lateral slope below buckling, D_b = {db * 1e3:.0f} mm",
                    f"{slope:.3f} N/mm, R^2 {r2:.3f} over {int(below.sum())} points",
                    "",
                    "linear",
                    "",
                )
            )
    res["lateral_vs_distance"] = (dist, lat)
    if plot_dir:
        _plot_forces(plot_dir, prof, res["buckling"], res["lateral_vs_distance"])
    return res


def _fit(x, y):
    slope, icpt = np.polyfit(x, y, 1)
    pred = slope * x + icpt
    ss = ((y - y.mean()) ** 2).sum()
    return slope, 1.0 - ((y - pred) ** 2).sum() / ss if ss > 0 else 1.0


def workspace(hand: HandSpec, plot_dir=None, grid: int = 5, out=print) -> dict:
    """Workspace size against average lateral force over D_b x D_l (paper Fig. 9)."""
    _, de, _, s = _geometry(hand)
    rows = []
    for db, dl in itertools.product(SWEEP_DB, SWEEP_DL):
        size = _native.finger_workspace_size(db, de, dl, s)
        prof = _native.force_profile(db, de, dl, s, grid=grid)
        lat = prof["force"][prof["direction"] > 0].mean()
        rows.append((db, dl, float(np.prod(size)) * 1e6, float(lat)))
        out(
            _line(
                f"D_b = {db * 1e3:.0f} mm, D_l = {dl * 1e3:.0f} mm",
                f"workspace box {np.prod(size) * 1e6:.1f} cm^3, lateral average {lat:.2f}",
                "N",
            )
        )
    vol = np.array([r[2] for r in rows])
    lat = np.array([r[3] for r in rows])
    rho = _spearman(vol, lat)
    out(
        _line(
            "rank correlation of workspace and lateral force",
            f"{rho:.2f}",
            "",
            "negative: larger workspace, smaller force",
            "",
        )
    )
    if plot_dir:
        _plot_workspace(plot_dir, rows)
    return {"rows": rows, "spearman": rho}


def _spearman(a, b):
    ra = np.argsort(np.argsort(a))
    rb = np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def kinematics(hand: HandSpec, plot_dir=None, grid: int = 5, load=(0.5, 0.0, 0.0), out=print) -> dict:
    """Simulated platform pose against the rigid FK, unloaded and under a tip load."""
    e = _native.kinematic_error(*_geometry(hand), grid=grid, load=tuple(load))
    pos_mm = e[:, 0] * 1e3
    rot_deg = np.degrees(e[:, 1])
    note = "not comparable: the simulated links are the rigid-link model plus a compliance, so they have no build error"
    out(
        _line(
            "position MAE unloaded (x, y, z)",
            " ".join(f"{v:.3f}" for v in pos_mm[0]),
            "mm",
            f"{' '.join(map(str, PAPER_KIN_POS_MM))}",
            f"mm, {note}",
        )
    )
    out(
        _line(
            "orientation MAE unloaded (x, y, z)",
            " ".join(f"{v:.3f}" for v in rot_deg[0]),
            "deg",
            f"{' '.join(map(str, PAPER_KIN_ROT_DEG))}",
            f"deg, {note}",
        )
    )
    out(_line(f"position MAE under {load[0]:.1f} N sideways (x, y, z)", " ".join(f"{v:.2f}" for v in pos_mm[1]), "mm"))
    out(
        _line(
            f"orientation MAE under {load[0]:.1f} N sideways (x, y, z)", " ".join(f"{v:.2f}" for v in rot_deg[1]), "deg"
        )
    )
    if plot_dir:
        _plot_kinematics(plot_dir, pos_mm, rot_deg)
    return {"position_mm": pos_mm, "orientation_deg": rot_deg}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plot_forces(plot_dir, prof, buck, latd):
    plt = _plt()
    os.makedirs(plot_dir, exist_ok=True)
    fig = plt.figure(figsize=(15, 6))
    for d, name in enumerate(prof["directions"]):
        ax = fig.add_subplot(2, 3, d + 1, projection="3d")
        sel = prof["direction"] == d
        a = prof["actuation"][sel] * 1e3
        sc = ax.scatter(a[:, 0], a[:, 1], a[:, 2], c=prof["force"][sel], cmap="viridis", s=30)
        ax.set(title=f"{name} force (N)", xlabel="a0 (mm)", ylabel="a1 (mm)", zlabel="a2 (mm)")
        fig.colorbar(sc, ax=ax, shrink=0.6)
    ax = fig.add_subplot(2, 3, 6)
    pts, fb = buck
    ax.bar(range(4), fb, label="simulated")
    ax.plot(range(4), PAPER_BUCKLING, "ko--", label="paper")
    ax.set(
        xticks=range(4),
        xticklabels=[f"{p[1] * 1e3:+.1f}" for p in pts],
        xlabel="y (mm), outer to inner",
        ylabel="max lateral force (N)",
        title="buckling",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(plot_dir, "force_profile.png"), dpi=90)
    plt.close(fig)
    dist, lat = latd
    fig, ax = plt.subplots(figsize=(5, 4))
    for db, f in lat.items():
        ax.plot(dist * 1e3, f, "o-", label=f"D_b = {db * 1e3:.0f} mm")
    ax.set(
        xlabel="actuation distance (mm)",
        ylabel="mean lateral force (N)",
        title="lateral force vs distance (paper Fig. 7f)",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(plot_dir, "lateral_vs_distance.png"), dpi=100)
    plt.close(fig)


def _plot_workspace(plot_dir, rows):
    plt = _plt()
    os.makedirs(plot_dir, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for db, dl, vol, lat in rows:
        ax.scatter(vol, lat, s=40)
        ax.annotate(f"{db * 1e3:.0f}/{dl * 1e3:.0f}", (vol, lat), fontsize=8)
    ax.set(
        xlabel="workspace box (cm^3)",
        ylabel="average lateral force (N)",
        title="workspace vs force, labels D_b/D_l mm (paper Fig. 9)",
    )
    fig.tight_layout()
    fig.savefig(os.path.join(plot_dir, "workspace_vs_force.png"), dpi=100)
    plt.close(fig)


def _plot_kinematics(plot_dir, pos_mm, rot_deg):
    plt = _plt()
    os.makedirs(plot_dir, exist_ok=True)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    x = np.arange(3)
    a.bar(x - 0.2, pos_mm[0], 0.4, label="unloaded")
    a.bar(x + 0.2, pos_mm[1], 0.4, label="loaded")
    a.set(xticks=x, xticklabels=["x", "y", "z"], ylabel="MAE (mm)", title="position")
    b.bar(x - 0.2, rot_deg[0], 0.4, label="unloaded")
    b.bar(x + 0.2, rot_deg[1], 0.4, label="loaded")
    b.set(xticks=x, xticklabels=["x", "y", "z"], ylabel="MAE (deg)", title="orientation")
    a.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(plot_dir, "kinematics.png"), dpi=100)
    plt.close(fig)
