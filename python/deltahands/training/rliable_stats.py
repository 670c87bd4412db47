"""Few-run statistics of a benchmark, the RL community's standard for comparing a handful of
seeds (Agarwal et al., "Deep RL at the Edge of the Statistical Precipice", NeurIPS 2021),
computed with their `rliable` package:

- the interquartile mean (IQM) of the final success of each cell (task x action space), with
  a stratified bootstrap 95% interval over its seeds;
- the probability of improvement P(X > Y) of each pair of action spaces of a task (the
  chance that a run of X ends with higher success than a run of Y, ties counting half), with
  its interval;
- a performance profile per task (the fraction of runs whose final success exceeds each
  threshold), drawn by the report.

A difference is called significant when P(X > Y) is above 0.5 and its interval excludes
0.5. With 3 to 5 seeds a cell the intervals are wide; that is the point of showing them.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..errors import MissingExtraError

CONFIDENCE = 0.95
REPS = 2000
#: Seeds of the bootstrap, so that a report regenerated from the same runs is the same.
SEED = 0


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError as exc:  # rliable, arch, pandas < 3: the [report] extra
        raise MissingExtraError(
            f"the benchmark report's statistics need rliable: pip install 'deltahands[report]' ({exc})", name="rliable"
        ) from None
    return library, metrics


def task_scores(data: dict) -> dict[str, dict[str, np.ndarray]]:
    """Final success per run: {task name: {action space: array (runs, 1)}}."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for c in data["cells"]:
        out.setdefault(c["task_name"], {})[c["space"]] = np.array([[r["final_success"]] for r in c["runs"]])
    return out


def task_statistics(scores: dict[str, np.ndarray]) -> dict:
    """IQM with interval per action space and P(X > Y) with interval per ordered pair."""
    library, metrics = _rliable()
    iqm = lambda x: np.array([metrics.aggregate_iqm(x)])  # noqa: E731
    rng = np.random.RandomState(SEED)
    points, intervals = library.get_interval_estimates(
        scores, iqm, reps=REPS, confidence_interval_size=CONFIDENCE, random_state=rng
    )
    out = {
        "iqm": {k: (float(points[k][0]), float(intervals[k][0, 0]), float(intervals[k][1, 0])) for k in scores},
        "poi": {},
    }
    pairs = {f"{a},{b}": (scores[a], scores[b]) for a, b in itertools.permutations(scores, 2)}
    if pairs:
        rng = np.random.RandomState(SEED)
        p, ci = library.get_interval_estimates(
            pairs, metrics.probability_of_improvement, reps=REPS, confidence_interval_size=CONFIDENCE, random_state=rng
        )
        for k in pairs:
            a, b = k.split(",", 1)
            lo, hi = np.asarray(ci[k], dtype=float).reshape(-1)[:2]
            out["poi"][(a, b)] = (float(np.asarray(p[k]).reshape(-1)[0]), float(lo), float(hi))
    return out


def verdict(task: str, st: dict) -> str:
    """One sentence: which action space learns the task best, and whether it is significant."""
    ranked = sorted(st["iqm"], key=lambda k: -st["iqm"][k][0])
    best = ranked[0]
    lo_hi = st["iqm"][best]
    iqm = f"{100 * lo_hi[0]:.0f}% [{100 * lo_hi[1]:.0f}, {100 * lo_hi[2]:.0f}]"
    head = f"**{task}**: {best} learns it best (IQM final success {iqm})"
    if len(ranked) == 1:
        return head + "; it is the only action space."
    second = ranked[1]
    p, lo, hi = st["poi"][(best, second)]
    sig = lo > 0.5
    return f"{head}; against the next, {second}, P(better) = {p:.2f} [{lo:.2f}, {hi:.2f}]: " + (
        "significant (the interval excludes 0.5)." if sig else "not significant (the interval includes 0.5)."
    )


def profile_figure(task: str, scores: dict[str, np.ndarray], path: str, colours: dict | None = None) -> str:
    """The performance profile of a task's action spaces: the fraction of runs whose final
    success exceeds tau, for tau in [0, 1], with rliable's bootstrap band."""
    library, _ = _rliable()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    taus = np.linspace(0.0, 1.0, 51)
    prof, cis = library.create_performance_profile(scores, taus, reps=REPS, confidence_interval_size=CONFIDENCE)
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(
        prof, taus, performance_profile_cis=cis, colors=colours, xlabel=r"final success $\tau$", ax=ax
    )
    ax.set_title(f"{task}: performance profile", fontsize=11)
    lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
