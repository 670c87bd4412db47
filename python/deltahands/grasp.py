"""The paper's grasp evaluation (Table I): force closure and ``Q_LRW`` of random grasps.

``quality`` is the metric alone; ``evaluate`` runs the paper's sampling of a hand on a
YCB object; ``table`` runs hands x objects and ``markdown``, ``write_json`` and ``plot``
present it. The computation is in Rust (``crates/deltahands-grasp``); see docs/grasp.md.
"""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from . import _native
from ._arrays import as_f64
from .errors import ArgumentError, UnknownNameError
from .hands import resolve_hand

#: The sampler's and the metric's defaults, as the Rust grasp crate sets them: ``mu``,
#: ``cone_edges``, ``actuator_range`` (m), ``squeeze`` (m), ``contact_tolerance`` (m),
#: ``heights``, ``yaws`` (rad), ``palm_clearance`` (m).
DEFAULTS = dict(_native.grasp_defaults())
#: The paper's hands, in its order of comparison, and its friction coefficient (the
#: default ``mu``).
PAPER_HANDS = ("paper-5", "paper-9", "paper-12")
PAPER_MU = DEFAULTS["mu"]
#: The paper's Table I: force closures out of 20,000 samples and mean Q_LRW, per object
#: (its objects are unnamed), 5- then 9-actuator hand.
PAPER_FORCE_CLOSURES = {
    "paper-5": (720, 1110, 760, 1025, 291, 1098, 1034, 564, 765, 809, 804, 412),
    "paper-9": (586, 872, 643, 881, 218, 926, 942, 516, 661, 708, 674, 386),
}
PAPER_Q = {
    "paper-5": (130.216, 95.642, 102.964, 92.776, 131.036, 126.796, 63.981, 76.483, 76.442, 85.983, 75.161, 23.067),
    "paper-9": (132.105, 95.312, 115.514, 95.616, 128.247, 122.690, 64.350, 65.742, 74.753, 88.252, 52.418, 48.967),
}
#: Samples are computed in chunks of this many, so that a progress bar can move.
CHUNK = 1000


def objects() -> list[str]:
    """The YCB ids of the evaluation."""
    return list(_native.grasp_objects())


def object_info(name: str) -> dict:
    """An object's id, mass (kg), centre of mass and rho (m), top height (m) and parts."""
    return dict(_native.grasp_object(name))


def quality(points, normals, center, rho, mu: float | None = None, cone_edges: int | None = None):
    """Force closure and epsilon (``Q_LRW``) of a grasp, or of a batch of grasps.

    ``points`` and ``normals`` are (n, 3), or (B, n, 3) for B grasps of n contacts;
    normals are unit vectors pointing into the object. ``center`` is the object's centre
    of mass, (3,) or (B, 3); ``rho`` its largest centre-to-surface distance, a float or
    (B,). ``mu`` and ``cone_edges`` default (None) to ``DEFAULTS``. Returns
    ``(force_closure, epsilon)``: a bool and a float, or arrays of B.
    """
    p = as_f64(points, "points")
    n = as_f64(normals, "normals")
    c = as_f64(center, "center")
    r = as_f64(rho, "rho")
    single = p.ndim == 2
    if p.ndim not in (2, 3) or p.shape[-1] != 3:
        raise ArgumentError(f"argument `points`: expected shape (n, 3) or (B, n, 3), got {p.shape}")
    if n.shape != p.shape:
        raise ArgumentError(f"argument `normals`: expected the shape of points, {p.shape}, got {n.shape}")
    if single:
        p, n = p[None], n[None]
    b = p.shape[0]
    if c.shape == (3,):
        c = np.broadcast_to(c, (b, 3))
    if c.shape != (b, 3):
        raise ArgumentError(f"argument `center`: expected shape (3,) or ({b}, 3), got {c.shape}")
    if np.ndim(rho) == 0:  # as_f64 makes a scalar 1-d
        r = np.full(b, float(r[0]))
    if r.shape != (b,):
        raise ArgumentError(f"argument `rho`: expected a float or shape ({b},), got {r.shape}")
    if mu is not None and (isinstance(mu, bool) or not isinstance(mu, (int, float))):
        raise ArgumentError(f"argument `mu`: expected a number >= 0, got {mu!r}")
    if cone_edges is not None and (
        isinstance(cone_edges, bool) or not isinstance(cone_edges, (int, np.integer)) or cone_edges < 3
    ):
        raise ArgumentError(f"argument `cone_edges`: expected an integer >= 3, got {cone_edges!r}")
    fc, eps = _native.grasp_quality(
        np.ascontiguousarray(p),
        np.ascontiguousarray(n),
        np.ascontiguousarray(c),
        np.ascontiguousarray(r),
        None if mu is None else float(mu),
        None if cone_edges is None else int(cone_edges),
    )
    if single:
        return bool(fc[0]), float(eps[0])
    return fc, eps


def parse_hand(text: str):
    """``paper-9`` or ``paper-9:synergy:circle`` (also a TOML path before the colon) to
    ``(label, HandSpec, space)`` with space ``actuators`` or ``synergy:<name>``."""
    base, _, space = text.partition(":")
    return text, resolve_hand(base), (space or "actuators")


def _check_objects(names):
    known = objects()
    out = []
    for name in names:
        match = [o for o in known if o == name or o.split("_")[0] == name]
        if not match:
            raise UnknownNameError(f"unknown object `{name}` (argument `objects`); allowed: {', '.join(known)}")
        out.append(match[0])
    return out


def evaluate(hand, obj: str, samples: int = 20_000, seed: int = 0, progress=None, **params) -> dict:
    """Table I figures of one hand (a ``parse_hand`` string or a HandSpec) on one object.

    ``params`` go to the sampler: ``mu``, ``cone_edges``, ``actuator_range`` (m),
    ``squeeze`` (m), ``contact_tolerance`` (m); each left out is ``DEFAULTS``'. ``progress`` is
    called with the number of samples done after each chunk.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ArgumentError(f"argument `samples`: expected an integer >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise ArgumentError(f"argument `seed`: expected an integer in [0, 2^64), got {seed!r}")
    label, spec, space = parse_hand(hand) if isinstance(hand, str) else (hand.name, hand, "actuators")
    (obj,) = _check_objects([obj])
    fc, eps, contacts = [], [], []
    d = None
    for start in range(0, samples, CHUNK):
        count = min(CHUNK, samples - start)
        d = _native.grasp_samples(spec, obj, int(seed), start, count, space, **params)
        fc.append(d["force_closure"])
        eps.append(d["epsilon"])
        contacts.append(d["contacts"])
        if progress is not None:
            progress(count)
    fc = np.concatenate(fc)
    eps = np.concatenate(eps)
    contacts = np.concatenate(contacts)
    n_fc = int(fc.sum())
    return {
        "hand": label,
        "object": obj,
        "samples": int(samples),
        "force_closures": n_fc,
        "mean_q": float(eps[fc].mean()) if n_fc else None,
        "touching": int((contacts > 0).sum()),
        "three_or_more_contacts": int((contacts >= 3).sum()),
        "poses": int(len(d["height"])),
        "blocked_poses": int(np.isnan(d["first_touch"]).sum()),
    }


def table(hands=PAPER_HANDS, objs=None, samples: int = 20_000, seed: int = 0, progress: bool = False, **params) -> dict:
    """Every hand on every object; a dict with the cells, the settings and the wall time."""
    objs = _check_objects(objs if objs is not None else objects())
    hands = list(hands)
    for h in hands:
        parse_hand(h)
    bar = None
    if progress:
        try:  # tqdm comes with the [train] extra
            from tqdm import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            bar = tqdm(total=samples * len(hands) * len(objs), unit="grasp", unit_scale=True, desc="grasps")
    t0 = time.perf_counter()
    cells = []
    try:
        for o in objs:
            for h in hands:
                if bar is not None:
                    bar.set_postfix_str(f"{o} {h}")
                cells.append(evaluate(h, o, samples, seed, progress=bar.update if bar else None, **params))
    finally:
        if bar is not None:
            bar.close()
    return {
        "hands": hands,
        "objects": objs,
        "samples": samples,
        "seed": seed,
        "params": {"mu": DEFAULTS["mu"], "cone_edges": DEFAULTS["cone_edges"], **params},
        "threads": _threads(),
        "wall_time_s": time.perf_counter() - t0,
        "cells": cells,
    }


def _threads():
    env = os.environ.get("RAYON_NUM_THREADS")
    return int(env) if env and env.isdigit() and int(env) > 0 else os.cpu_count()


def cell(result: dict, obj: str, hand: str) -> dict:
    return next(c for c in result["cells"] if c["object"] == obj and c["hand"] == hand)


def ratios(result: dict, a: str = "paper-5", b: str = "paper-9") -> dict:
    """Per object, ``a``'s force closures and mean Q over ``b``'s (None where undefined)."""
    out = {}
    for o in result["objects"]:
        ca, cb = cell(result, o, a), cell(result, o, b)
        fc = ca["force_closures"] / cb["force_closures"] if cb["force_closures"] else None
        q = ca["mean_q"] / cb["mean_q"] if ca["mean_q"] and cb["mean_q"] else None
        out[o] = {"force_closures": fc, "q": q}
    return out


def _fmt(v, spec):
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def markdown(result: dict) -> str:
    """The table in the paper's layout: objects as columns, per hand its force closures
    and its mean Q over them, then the 5/9 ratios when both hands are present."""
    objs, hands = result["objects"], result["hands"]
    short = [o.split("_")[0] for o in objs]
    lines = [
        "| | hand | " + " | ".join(short) + " |",
        "|---|---|" + "---:|" * len(objs),
    ]
    for i, h in enumerate(hands):
        row = [str(cell(result, o, h)["force_closures"]) for o in objs]
        lines.append(f"| {'# force closure' if i == 0 else ''} | {h} | " + " | ".join(row) + " |")
    for i, h in enumerate(hands):
        row = [_fmt(cell(result, o, h)["mean_q"], ".4f") for o in objs]
        lines.append(f"| {'mean Q_LRW' if i == 0 else ''} | {h} | " + " | ".join(row) + " |")
    if "paper-5" in hands and "paper-9" in hands:
        r = ratios(result)
        lines.append(
            "| 5/9 ratio | force closures | " + " | ".join(_fmt(r[o]["force_closures"], ".2f") for o in objs) + " |"
        )
        lines.append("| 5/9 ratio | mean Q | " + " | ".join(_fmt(r[o]["q"], ".2f") for o in objs) + " |")
    lines.append("")
    lines.append(
        "Objects: " + ", ".join(objs) + f". {result['samples']} samples per object and hand, seed {result['seed']}."
    )
    return "\n".join(lines)


def summary_lines(result: dict) -> list[str]:
    """The comparison with the paper's claims, one line each."""
    if not ("paper-5" in result["hands"] and "paper-9" in result["hands"]):
        return []
    r = ratios(result)
    fc = [v["force_closures"] for v in r.values() if v["force_closures"] is not None]
    q = [v["q"] for v in r.values() if v["q"] is not None]
    more = sum(1 for v in fc if v > 1)
    p5, p9 = np.array(PAPER_FORCE_CLOSURES["paper-5"]), np.array(PAPER_FORCE_CLOSURES["paper-9"])
    pq = np.array(PAPER_Q["paper-5"]) / np.array(PAPER_Q["paper-9"])
    out = [
        f"5/9 force-closure ratio over {len(fc)} objects with closures: {min(fc):.2f} to {max(fc):.2f}, median "
        f"{np.median(fc):.2f} (paper {np.min(p5 / p9):.2f} to {np.max(p5 / p9):.2f}, median {np.median(p5 / p9):.2f})"
        if fc
        else "5/9 force-closure ratio: no object with closures",
        f"objects where the 5-actuator hand finds more force closures: {more} of {len(fc)} (paper: 12 of 12)",
        f"5/9 mean-Q ratio: {min(q):.2f} to {max(q):.2f}, median {np.median(q):.2f} (paper {pq.min():.2f} to "
        f"{pq.max():.2f}, median {np.median(pq):.2f})"
        if q
        else "5/9 mean-Q ratio: undefined",
    ]
    empty = [o for o, v in r.items() if v["force_closures"] is None]
    if empty:
        out.append("objects without any force closure for the 9-actuator hand: " + ", ".join(empty))
    return out


def write_json(result: dict, path: str) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
        f.write("\n")


def plot(result: dict, path: str) -> None:
    """Grouped bars per object: force closures (top) and mean Q_LRW (bottom) per hand."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objs, hands = result["objects"], result["hands"]
    x = np.arange(len(objs))
    w = 0.8 / len(hands)
    fig, (a, b) = plt.subplots(2, 1, figsize=(max(6.0, 0.9 * len(objs) + 2), 6.5), sharex=True)
    for i, h in enumerate(hands):
        cells = [cell(result, o, h) for o in objs]
        off = x - 0.4 + w * (i + 0.5)
        a.bar(off, [c["force_closures"] for c in cells], w, label=h)
        b.bar(off, [c["mean_q"] or 0.0 for c in cells], w, label=h)
    a.set(ylabel=f"force closures of {result['samples']}", title="grasp evaluation (paper Table I layout)")
    b.set(ylabel="mean Q_LRW over force closures", xticks=x)
    b.set_xticklabels([o.replace("_", " ", 1) for o in objs], rotation=35, ha="right", fontsize=8)
    a.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = [
    "quality",
    "objects",
    "object_info",
    "evaluate",
    "table",
    "ratios",
    "markdown",
    "summary_lines",
    "write_json",
    "plot",
    "parse_hand",
    "PAPER_HANDS",
]
