"""``deltahands report RESULTS_DIR``: the benchmark's table and figures.

Reads what ``deltahands benchmark`` wrote (``suite.yaml``, ``status.json``, the finished runs
under ``runs/`` and the random-action measures under ``random_actions/``) and writes into
``RESULTS_DIR/report/`` (or ``out``): ``report.md`` (a Markdown table, one row per task and
action space, with 95% bootstrap intervals across seeds, and a table aggregated over tasks),
``cells.csv`` and ``runs.csv`` (the same numbers, per cell and per run), ``curves_TASK.png``
(learning curves per task, one line per action space, the mean over seeds with its shaded
interval) and ``aggregates.png`` (bar charts of the aggregate metrics).

Metrics per run, from its evaluation curve (``eval.csv``: the deterministic policy on
held-out episodes during training and, last, on ``eval.episodes_final`` episodes) and its
``summary.json``:

- final success: the success rate of the last evaluation;
- success AUC: the area under the success curve divided by the run's env steps, i.e. the
  mean success rate over training (the curve linear between evaluations, flat from 0 to the
  first one), in [0, 1];
- env steps to 50% success: where the curve first reaches 0.5 (linear between
  evaluations); a run that never does counts its total env steps (right-censored: the
  table says how many seeds reached it, and a mean with censored runs is a lower bound);
- wall time and env steps/s of the training (evaluations during training included).

Intervals: across the seeds of a cell, the percentile bootstrap of the mean
(``scipy.stats.bootstrap``, 10,000 resamples, fixed seed); aggregated over tasks, the
stratified bootstrap (each task's seeds resampled within the task, as rliable does) of the
mean over tasks of the per-task means. The random-action measure is one binomial sample
per cell: its interval is Wilson's.
"""

from __future__ import annotations

import csv
import glob
import json
import os

import numpy as np
import yaml

from ..errors import ArgumentError

CONFIDENCE = 0.95
RESAMPLES = 10_000


def _curve(key):
    """The registered task whose curve metric (the third column of eval.csv) is `key`:
    (short name, scale, unit, decimals)."""
    from .. import tasks

    for e in tasks.entries():
        if e.curve.key == key:
            return e.curve.name, e.curve.scale, e.curve.unit, e.curve.digits
    return key or "metric", 1.0, "", None


GROUP_COLOURS = {"paper-12": "tab:blue", "paper-9": "tab:orange", "paper-5": "tab:green", "synergy": "tab:red"}


# ---------------------------------------------------------------------------------------
# Metrics of one run


def read_curve(path: str) -> tuple[list[str], np.ndarray]:
    """(columns, rows as floats) of an eval.csv."""
    with open(path) as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    return cols, np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float).reshape(-1, len(cols))


def auc(t: np.ndarray, s: np.ndarray) -> float:
    """Mean of the success curve over [0, t_last]: flat before the first point, linear
    between points (several points at one step are averaged)."""
    t, s = _merge(t, s)
    if len(t) == 0 or t[-1] <= 0:
        return float(s[-1]) if len(s) else float("nan")
    if t[0] > 0:
        t, s = np.concatenate([[0.0], t]), np.concatenate([[s[0]], s])
    area = np.sum((t[1:] - t[:-1]) * (s[1:] + s[:-1]) / 2)
    return float(area / t[-1])


def steps_to(t: np.ndarray, s: np.ndarray, level: float = 0.5) -> tuple[float, bool]:
    """(env steps where the curve first reaches `level`, reached?); not reached: the last
    step (a right-censored value)."""
    t, s = _merge(t, s)
    hit = np.flatnonzero(s >= level)
    if len(hit) == 0:
        return float(t[-1]), False
    i = int(hit[0])
    if i == 0:
        return float(t[0]), True
    f = (level - s[i - 1]) / (s[i] - s[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1])), True


def _merge(t, s):
    """Sorted by step, repeated steps averaged."""
    t = np.asarray(t, float)
    s = np.asarray(s, float)
    u, inv = np.unique(t, return_inverse=True)
    return u, np.bincount(inv, weights=s) / np.bincount(inv)


def aids_text(cfg: dict) -> str:
    """The training aids a run's config turned on, in words (`none` when none was)."""
    from .aids import settings

    a = settings(cfg)  # every default filled in
    on = []
    d = a["demos"]
    if a["bc"]["enabled"]:
        on.append(f"BC on {d['episodes']} scripted demos (DART noise {d['noise']}, {a['bc']['epochs']} epochs)")
    if a["bc_during"]["enabled"]:
        b = a["bc_during"]
        on.append(
            f"a BC term during PPO (coefficient {b['coef']}, annealed to 0 at {b['anneal_timesteps']:,} env steps)"
        )
    if a["curriculum"]["enabled"]:
        c = a["curriculum"]
        on.append(
            f"{100 * c['fraction']:.0f}% of episodes started from demo states (annealed to 0 at "
            f"{c['anneal_timesteps']:,})"
        )
    return "; ".join(on) if on else "none"


def run_metrics(run_dir: str) -> dict:
    """The metrics of one finished run (see the module docstring), with its curve."""
    cols, rows = read_curve(os.path.join(run_dir, "eval.csv"))
    with open(os.path.join(run_dir, "summary.json")) as f:
        summary = json.load(f)
    meta = {}
    if os.path.isfile(os.path.join(run_dir, "meta.json")):
        with open(os.path.join(run_dir, "meta.json")) as f:
            meta = json.load(f)
    cfg = {}
    if os.path.isfile(os.path.join(run_dir, "config.yaml")):
        import yaml

        with open(os.path.join(run_dir, "config.yaml")) as f:
            cfg = yaml.safe_load(f) or {}
    ti, si = cols.index("timesteps"), cols.index("success_rate")
    key = next((c for c in cols if c not in ("timesteps", "success_rate", "wall_time")), None)
    t, s = rows[:, ti], rows[:, si]
    st, reached = steps_to(t, s)
    return {
        "run_dir": run_dir,
        "meta": meta,
        "aids": aids_text(cfg),
        "summary": summary,
        "curve_t": t,
        "curve_success": s,
        "curve_key": key,
        "curve_metric": rows[:, cols.index(key)] if key else None,
        "final_success": float(s[-1]),
        "success_auc": auc(t, s),
        "steps_to_50": st,
        "reached_50": reached,
        "final_metric": float(rows[-1, cols.index(key)]) if key else float("nan"),
        "wall_time_s": float(summary["wall_time_s"]),
        "env_steps_per_s": float(summary["env_steps_per_s"]),
        "timesteps": int(summary["timesteps"]),
    }


# ---------------------------------------------------------------------------------------
# Intervals


def _bootstrap(data, statistic, **kw):
    from scipy import stats

    rng = np.random.default_rng(0)
    try:
        return stats.bootstrap(data, statistic, rng=rng, **kw)
    except TypeError:  # scipy < 1.15 names it random_state
        return stats.bootstrap(data, statistic, random_state=rng, **kw)


def mean_ci(values, resamples: int = RESAMPLES) -> tuple[float, float, float]:
    """(mean, low, high): the 95% percentile bootstrap interval of the mean across seeds
    (a single value: an interval of zero width)."""
    x = np.asarray([v for v in values if np.isfinite(v)], float)
    if len(x) == 0:
        return (float("nan"),) * 3
    m = float(x.mean())
    if len(x) < 2 or np.all(x == x[0]):
        return m, m, m
    r = _bootstrap(
        (x,), np.mean, n_resamples=resamples, confidence_level=CONFIDENCE, method="percentile", vectorized=True
    )
    return m, float(r.confidence_interval.low), float(r.confidence_interval.high)


def stratified_mean_ci(strata, resamples: int = RESAMPLES) -> tuple[float, float, float]:
    """(mean over strata of each stratum's mean, low, high): the stratified percentile
    bootstrap, each stratum (a task's seeds) resampled within itself."""
    xs = [np.asarray([v for v in s if np.isfinite(v)], float) for s in strata]
    xs = [x for x in xs if len(x)]
    if not xs:
        return (float("nan"),) * 3
    m = float(np.mean([x.mean() for x in xs]))
    varying = [x for x in xs if len(x) >= 2 and not np.all(x == x[0])]
    fixed = sum(float(x.mean()) for x in xs if not (len(x) >= 2 and not np.all(x == x[0])))
    if not varying:
        return m, m, m
    n = len(xs)

    def stat(*samples, axis=-1):
        return (sum(np.mean(s, axis=axis) for s in samples) + fixed) / n

    r = _bootstrap(
        tuple(varying), stat, n_resamples=resamples, confidence_level=CONFIDENCE, method="percentile", vectorized=True
    )
    return m, float(r.confidence_interval.low), float(r.confidence_interval.high)


def curve_band(ts, ys, resamples: int = 2000):
    """On the union of the runs' evaluation steps: (steps, mean, low, high) of the runs'
    curves (each linear between its points)."""
    grid = np.unique(np.concatenate([_merge(t, y)[0] for t, y in zip(ts, ys, strict=False)]))
    Y = np.array([np.interp(grid, *_merge(t, y)) for t, y in zip(ts, ys, strict=False)])
    mean = Y.mean(axis=0)
    if len(Y) < 2:
        return grid, mean, mean, mean
    lo, hi = mean.copy(), mean.copy()
    vary = np.ptp(Y, axis=0) > 0
    if vary.any():
        r = _bootstrap(
            (Y[:, vary],),
            np.mean,
            n_resamples=resamples,
            confidence_level=CONFIDENCE,
            method="percentile",
            axis=0,
            vectorized=True,
        )
        lo[vary], hi[vary] = r.confidence_interval.low, r.confidence_interval.high
    return grid, mean, lo, hi


# ---------------------------------------------------------------------------------------
# Collecting a results folder


def _space_name(s):
    from .benchmark import space_name

    return space_name(s)


def collect(results_dir: str) -> dict:
    """Suite, status, cells (in the suite's order, with their finished runs and random-action
    measure) and the planned cells with no finished run."""
    from .benchmark import finished, slug

    path = os.path.join(results_dir, "suite.yaml")
    if not os.path.isfile(path):
        raise ArgumentError(
            f"argument `results_dir`: {results_dir!r} holds no suite.yaml (not a `deltahands benchmark` output)"
        )
    with open(path) as f:
        suite = yaml.safe_load(f)
    status = {}
    if os.path.isfile(os.path.join(results_dir, "status.json")):
        with open(os.path.join(results_dir, "status.json")) as f:
            status = json.load(f)
    cells, missing = [], []
    for entry in suite["tasks"]:
        from .benchmark import _fill_from_registry

        _fill_from_registry(entry)
        for space in entry["action_spaces"]:
            name = _space_name(space)
            d = os.path.join(results_dir, "runs", entry["task"], slug(name))
            runs = [run_metrics(r) for r in sorted(glob.glob(os.path.join(d, "s*")), key=_seed_of) if finished(r)]
            ra = None
            rp = os.path.join(results_dir, "random_actions", entry["task"], f"{slug(name)}.json")
            if os.path.isfile(rp):
                with open(rp) as f:
                    ra = json.load(f)
            cell = {
                "task": entry["task"],
                "task_name": entry["name"],
                "space": name,
                "group": space.get("group", name),
                "hand": space["hand"],
                "control": space.get("control", "actuators"),
                "budget": int(entry["timesteps"]),
                "runs": runs,
                "random": ra,
            }
            if runs:
                cells.append(cell)
            else:
                missing.append(cell)
    return {"suite": suite, "status": status, "cells": cells, "missing": missing}


def _seed_of(path):
    try:
        return int(os.path.basename(path)[1:])
    except ValueError:
        return 1 << 30


def cell_stats(cell: dict) -> dict:
    """Per-cell means and intervals of every metric."""
    runs = cell["runs"]
    out = {"seeds": len(runs), "reached_50": sum(r["reached_50"] for r in runs)}
    for k in ("final_success", "success_auc", "steps_to_50", "final_metric", "wall_time_s", "env_steps_per_s"):
        out[k] = mean_ci([r[k] for r in runs])
    ra = cell.get("random") or {}
    if ra.get("available"):
        out["random_fraction"] = (ra["fraction"], ra["ci95"][0], ra["ci95"][1])
        out["random_counts"] = (ra["useful"], ra["samples"])
    else:
        out["random_fraction"] = (float("nan"),) * 3
        out["random_counts"] = None
    dims = {r["meta"].get("action_dim") for r in runs} - {None}
    out["action_dim"] = dims.pop() if len(dims) == 1 else (ra.get("action_dim") if ra else None)
    out["curve_key"] = runs[0]["curve_key"]
    return out


# ---------------------------------------------------------------------------------------
# Formatting


def _steps(v: float) -> str:
    if not np.isfinite(v):
        return "n/a"
    if abs(v) >= 1e6:
        return f"{v / 1e6:.2f}M"
    if abs(v) >= 1e3:
        return f"{v / 1e3:.0f}k" if abs(v) >= 1e4 else f"{v / 1e3:.1f}k"
    return f"{v:.0f}"


def _ci(t, fmt) -> str:
    m, lo, hi = t
    if not np.isfinite(m):
        return "n/a"
    if lo == hi:
        return fmt(m)
    return f"{fmt(m)} [{fmt(lo)}, {fmt(hi)}]"


def _pct(v):
    return f"{100 * v:.0f}%"


def _metric_fmt(key):
    name, scale, unit, digits = _curve(key)

    def fmt(v):
        return f"{scale * v:.3g}" if digits is None else f"{scale * v:.{digits}f}"

    return name, unit, fmt


def _wall(v):
    return f"{v / 60:.1f} min" if v >= 60 else f"{v:.0f} s"


def markdown(data: dict, stats: list[dict], rl: dict | None = None) -> str:
    suite, status = data["suite"], data["status"]
    lines = [f"# Benchmark `{suite['name']}`: synergy action spaces", ""]
    if suite.get("description"):
        lines += [suite["description"], ""]
    if rl:
        from .rliable_stats import verdict

        lines += [
            "Which action space learns each task best (rliable: IQM of final success, probability of improvement):",
            "",
        ]
        lines += [f"- {verdict(task, st)}" for task, st in rl.items()] + [""]
    lines += _cells_table(data, stats)
    if rl:
        lines += _rliable_section(rl)
    lines += _aggregate_section(data)
    lines += _how_to_read()
    lines += _budgets_and_code(data, suite)
    lines += _provenance(data, status)
    lines.append("")
    return "\n".join(lines)


def _cells_table(data: dict, stats: list[dict]) -> list[str]:
    """The table of cells: one row per task and action space."""
    lines: list[str] = []
    lines += [
        "| task | action space | hand, control | action dims | seeds | final success | success AUC | env steps "
        "to 50% success | final task metric | wall time | env steps/s | random actions reaching a useful "
        "contact state |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell, st in zip(data["cells"], stats, strict=False):
        name, unit, mfmt = _metric_fmt(st["curve_key"])
        s50 = _ci(st["steps_to_50"], _steps)
        if st["reached_50"] < st["seeds"]:
            s50 = (
                ("≥ " if st["reached_50"] else "not reached: > ") + s50 + f" ({st['reached_50']}/{st['seeds']} reached)"
            )
        rf = st["random_fraction"]
        rtext = (
            "n/a"
            if st["random_counts"] is None
            else f"{_ci(rf, lambda v: f'{100 * v:.1f}%')} ({st['random_counts'][0]} of {st['random_counts'][1]})"
        )
        lines.append(
            f"| {cell['task_name']} | {cell['space']} | {cell['hand']}, {cell['control']} | "
            f"{st['action_dim'] if st['action_dim'] is not None else 'n/a'} | {st['seeds']} "
            f"| {_ci(st['final_success'], _pct)} | {_ci(st['success_auc'], lambda v: f'{v:.2f}')} | {s50} "
            f"| {name} {_ci(st['final_metric'], mfmt)} {unit} | {_ci(st['wall_time_s'], _wall)} | "
            f"{_ci(st['env_steps_per_s'], lambda v: f'{v:,.0f}')} | {rtext} |"
        )
    return lines


def _rliable_section(rl: dict) -> list[str]:
    """Per task: IQM with stratified bootstrap intervals, probabilities of improvement and
    the performance profile (`deltahands.training.rliable_stats`)."""
    from .rliable_stats import CONFIDENCE, REPS

    lines = [
        "",
        "## rliable statistics",
        "",
        f"Computed with `rliable` (Agarwal et al., NeurIPS 2021): the interquartile mean (IQM) of the runs' final "
        f"success with a stratified bootstrap {100 * CONFIDENCE:.0f}% interval ({REPS:,} resamples), and the "
        "probability of improvement P(row > column) that a run of the row's action space ends with higher final "
        "success than one of the column's (ties count half), with its interval. A difference is significant when "
        "P > 0.5 and its interval excludes 0.5.",
        "",
    ]
    for task, st in rl.items():
        spaces = list(st["iqm"])
        lines += [
            f"### {task}",
            "",
            "| action space | IQM final success | " + " | ".join(f"P(> {b})" for b in spaces) + " |",
        ]
        lines.append("|---|---|" + "---|" * len(spaces))
        for a in spaces:
            m, lo, hi = st["iqm"][a]
            cells = []
            for b in spaces:
                if a == b:
                    cells.append("")
                else:
                    p, plo, phi = st["poi"][(a, b)]
                    cells.append(f"{p:.2f} [{plo:.2f}, {phi:.2f}]{' *' if plo > 0.5 else ''}")
            lines.append(f"| {a} | {100 * m:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] | " + " | ".join(cells) + " |")
        lines += ["", f"![{task} performance profile](profile_{task}.png)", ""]
    lines.append("`*`: significant. The plain means with percentile-bootstrap intervals are in the table above.")
    return lines


def _aggregate_section(data: dict) -> list[str]:
    """The aggregate over the tasks that share every action space, and the figures."""
    lines: list[str] = []
    agg = aggregate(data)
    if agg:
        lines += [
            "",
            f"Aggregated over the tasks that have every one of these action spaces ({', '.join(agg['tasks'])}): "
            "the mean over tasks of the per-task means, with the stratified bootstrap interval (seeds resampled "
            "within each task).",
            "",
        ]
        lines += [
            "| action space | final success | success AUC | random actions reaching a useful state (mean over tasks) |",
            "|---|---|---|---|",
        ]
        for g, v in agg["groups"].items():
            rf = v["random_fraction"]
            lines.append(
                f"| {g} | {_ci(v['final_success'], _pct)} | {_ci(v['success_auc'], lambda x: f'{x:.2f}')} | "
                f"{'n/a' if not np.isfinite(rf) else f'{100 * rf:.1f}%'} |"
            )
    lines += ["", "![learning curves and aggregates](aggregates.png)", ""]
    for task in dict.fromkeys(c["task_name"] for c in data["cells"]):
        lines.append(f"![{task} learning curves](curves_{task}.png)")
    return lines


def _how_to_read() -> list[str]:
    """What each column means."""
    lines: list[str] = []
    lines += ["", "## How to read it", ""]
    lines += [
        "Each row is a cell: one task and one action space, trained with PPO and the task's one shipped config "
        "from several seeds. Numbers are means over the seeds with 95% percentile-bootstrap intervals across "
        "seeds (`scipy.stats.bootstrap`, 10,000 resamples) in brackets.",
        "",
        "- **final success**: the deterministic policy's success rate on the last evaluation (held-out "
        "episodes, `eval.episodes_final` of them).",
        "- **success AUC**: the area under the success curve divided by the run's env steps, the mean success "
        "rate over training (0 to 1): how early and how well it learns.",
        "- **env steps to 50% success**: where the success curve first reaches 50% (linear between "
        "evaluations); a run that never does counts its whole budget, so a mean with unreached runs is a lower "
        "bound (marked ≥).",
        "- **final task metric**: the task's own measure at the last evaluation (cube: final pose error, "
        "position plus 0.05 m/rad of yaw; cap: turns opened; cloth: normalised performance).",
        "- **wall time, env steps/s**: of the training run including its evaluations, on the machine below.",
        "- **random actions reaching a useful contact state** (training-free, in the spirit of the paper's "
        "random grasp search): of N sequences of uniformly random absolute actions, each held for a while, from "
        "the task's start state, the fraction that ends in the task's useful state; Wilson 95% interval.",
        "",
    ]
    return lines


def _budgets_and_code(data: dict, suite: dict) -> list[str]:
    """Each task's useful state and budget, each cell's aids and commits."""
    lines: list[str] = []
    lines += ["Useful contact states and budgets:", ""]
    for entry in suite["tasks"]:
        c = next((c for c in data["cells"] if c["task"] == entry["task"]), None)
        ra = (c or {}).get("random") or {}
        state = ra.get("state") or ra.get("reason") or "not measured"
        detail = (
            f" ({ra['samples']} sequences of {ra['sequence']} actions, each held {ra['hold_steps']} env steps)"
            if ra.get("available")
            else ""
        )
        lines.append(
            f"- {entry['name']}: {entry['timesteps']:,} env steps per run, seeds "
            f"{entry.get('seeds', suite['seeds'])}; useful state: {state}{detail}."
        )
    lines += ["", "Training aids and code of each cell (from each run's `config.yaml` and `meta.json`):", ""]
    for c in data["cells"]:
        if not c["runs"]:
            continue
        aids = sorted({r.get("aids", "none") for r in c["runs"]})
        seeds = sorted(r["meta"].get("seed") for r in c["runs"] if r["meta"].get("seed") is not None)
        cm = sorted(
            {
                ((r["meta"].get("git") or {}).get("commit") or "unknown")[:7]
                + ("+" if (r["meta"].get("git") or {}).get("dirty") else "")
                for r in c["runs"]
            }
        )
        lines.append(
            f"- {c['task_name']}, {c['space']}: seeds {seeds}; aids: {' / '.join(aids)}; commit "
            f"{', '.join(f'`{x}`' for x in cm)} (`+`: uncommitted changes)."
        )
    return lines


def _provenance(data: dict, status: dict) -> list[str]:
    """Runs, commits, versions and machines behind the table."""
    lines: list[str] = []
    lines += ["", "## Provenance", ""]
    runs = [r for c in data["cells"] for r in c["runs"]]
    commits = sorted(
        {
            (r["meta"].get("git") or {}).get("commit", "unknown")
            + (" (uncommitted changes)" if (r["meta"].get("git") or {}).get("dirty") else "")
            for r in runs
        }
    )
    vers = {}
    for r in runs:
        for k, v in (r["meta"].get("versions") or {}).items():
            vers.setdefault(k, set()).add(v)
    mach = {json.dumps(r["meta"].get("machine"), sort_keys=True) for r in runs if r["meta"].get("machine")}
    total = sum(r["wall_time_s"] for r in runs)
    lines.append(f"- {len(runs)} finished runs, {total / 3600:.2f} h of training wall time in all.")
    lines.append(f"- git commit: {', '.join(f'`{c}`' for c in commits)}.")
    lines.append(
        "- versions: " + ", ".join(f"{k} {'/'.join(sorted(str(x) for x in v))}" for k, v in vers.items()) + "."
    )
    for m in mach:
        d = json.loads(m)
        lines.append(f"- machine: {d.get('platform')}, {d.get('cpus')} CPUs.")
    if status.get("skipped_tasks"):
        for t, why in status["skipped_tasks"].items():
            lines.append(f"- task `{t}` skipped: {why}.")
    if status.get("failed"):
        for k, why in status["failed"].items():
            lines.append(f"- run `{k}` failed: {why}.")
    if data["missing"]:
        lines.append(
            "- cells with no finished run yet: "
            + ", ".join(f"{c['task_name']} {c['space']}" for c in data["missing"])
            + "."
        )
    return lines


def aggregate(data: dict) -> dict | None:
    """Per action-space group present in every reported task: the stratified-bootstrap mean
    over tasks of final success and success AUC."""
    tasks = list(dict.fromkeys(c["task_name"] for c in data["cells"]))
    if len(tasks) < 2:
        return None
    by = {}
    for c in data["cells"]:
        by.setdefault(c["group"], {})[c["task_name"]] = c
    groups = {}
    for g, per in by.items():
        if set(per) != set(tasks):
            continue
        cs = [per[t] for t in tasks]
        rf = [(c.get("random") or {}).get("fraction", float("nan")) for c in cs]
        groups[g] = {
            "final_success": stratified_mean_ci([[r["final_success"] for r in c["runs"]] for c in cs]),
            "success_auc": stratified_mean_ci([[r["success_auc"] for r in c["runs"]] for c in cs]),
            "random_fraction": float(np.mean(rf)) if all(np.isfinite(rf)) else float("nan"),
        }
    return {"tasks": tasks, "groups": groups} if groups else None


# ---------------------------------------------------------------------------------------
# Figures


def _step_unit(max_steps: float) -> tuple[float, str]:
    """Scale and axis words for env steps: millions, or thousands for short runs."""
    return (1e-6, "millions") if max_steps >= 1e5 else (1e-3, "thousands")


def _colour(cell, i):
    g = cell["group"]
    return GROUP_COLOURS.get(g, GROUP_COLOURS.get(cell["space"], f"C{i % 10}"))


def plot_curves(data: dict, out: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for task in dict.fromkeys(c["task_name"] for c in data["cells"]):
        cells = [c for c in data["cells"] if c["task_name"] == task]
        key = cells[0]["runs"][0]["curve_key"]
        name, unit, _ = _metric_fmt(key)
        scale = _curve(key)[1]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        xs, xunit = _step_unit(max(r["curve_t"].max() for c in cells for r in c["runs"]))
        for i, c in enumerate(cells):
            col = _colour(c, i)
            label = f"{c['space']} ({len(c['runs'])} seeds)"
            g, m, lo, hi = curve_band([r["curve_t"] for r in c["runs"]], [r["curve_success"] for r in c["runs"]])
            axes[0].plot(g * xs, m, "-o", ms=3, color=col, label=label)
            axes[0].fill_between(g * xs, lo, hi, color=col, alpha=0.2, lw=0)
            if key:
                g, m, lo, hi = curve_band(
                    [r["curve_t"] for r in c["runs"]], [scale * r["curve_metric"] for r in c["runs"]]
                )
                axes[1].plot(g * xs, m, "-o", ms=3, color=col, label=label)
                axes[1].fill_between(g * xs, lo, hi, color=col, alpha=0.2, lw=0)
        axes[0].set(
            xlabel=f"env steps ({xunit})",
            ylabel="success rate (deterministic policy)",
            ylim=(-0.02, 1.02),
            title=f"{task}: success",
        )
        axes[1].set(xlabel=f"env steps ({xunit})", ylabel=f"{name} ({unit})", title=f"{task}: {name} at episode end")
        axes[0].legend(fontsize=8, loc="best")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle(f"{task}: mean over seeds, shaded 95% bootstrap interval", fontsize=10)
        fig.tight_layout()
        p = os.path.join(out, f"curves_{task}.png")
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_aggregates(data: dict, stats: list[dict], out: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(c["task_name"] for c in data["cells"]))
    xs, xunit = _step_unit(max(c["budget"] for c in data["cells"]))
    panels = [
        ("final_success", "final success rate", 1.0),
        ("success_auc", "success AUC (mean success over training)", 1.0),
        ("steps_to_50", f"env steps to 50% success ({xunit}; budget if not reached)", xs),
        ("random_fraction", "random action sequences reaching a useful contact state", 1.0),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.2))
    width = 0.8 / max(len([c for c in data["cells"] if c["task_name"] == t]) for t in tasks)
    legend = {}
    for ti, task in enumerate(tasks):
        idx = [i for i, c in enumerate(data["cells"]) if c["task_name"] == task]
        for j, i in enumerate(idx):
            c, st = data["cells"][i], stats[i]
            x = ti - 0.4 + width * (j + 0.5)
            col = _colour(c, j)
            for ax, (k, _, scale) in zip(axes, panels, strict=False):
                m, lo, hi = (scale * v for v in st[k])
                if not np.isfinite(m):
                    continue
                h = ax.bar(x, m, width * 0.9, color=col, yerr=[[m - lo], [hi - m]], capsize=2, ecolor="0.2")
                if k == "steps_to_50" and st["reached_50"] < st["seeds"]:
                    ax.text(x, m, f"{st['reached_50']}/{st['seeds']}", ha="center", va="bottom", fontsize=7)
                legend.setdefault(c["group"], h)
    for ax, (k, title, _) in zip(axes, panels, strict=False):
        ax.set_xticks(range(len(tasks)), tasks, fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        if k in ("final_success", "success_auc"):
            ax.set_ylim(0, 1.05)
    axes[0].legend(list(legend.values()), list(legend), fontsize=8, loc="best")
    fig.suptitle(
        f"suite {data['suite']['name']}: means with 95% intervals (bootstrap across seeds; Wilson for random actions)",
        fontsize=10,
    )
    fig.tight_layout()
    p = os.path.join(out, "aggregates.png")
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


# ---------------------------------------------------------------------------------------
# Writing


CELL_FIELDS = [
    "final_success",
    "success_auc",
    "steps_to_50",
    "final_metric",
    "wall_time_s",
    "env_steps_per_s",
    "random_fraction",
]


def write_report(results_dir: str, out: str | None = None) -> dict:
    """Write report.md, cells.csv, runs.csv and the figures; return their paths and the
    cells' statistics."""
    data = collect(results_dir)
    if not data["cells"]:
        raise ArgumentError(f"argument `results_dir`: {results_dir!r} has no finished run yet")
    out = out or os.path.join(results_dir, "report")
    os.makedirs(out, exist_ok=True)
    stats = [cell_stats(c) for c in data["cells"]]
    from ..errors import MissingExtraError
    from . import rliable_stats

    scores = rliable_stats.task_scores(data)
    try:
        rl = {task: rliable_stats.task_statistics(sc) for task, sc in scores.items()}
    except MissingExtraError as e:  # the report without them, saying so
        rl, scores = None, {}
        print(f"deltahands report: no rliable statistics: {e}")
    md = markdown(data, stats, rl)
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write(md)
    with open(os.path.join(out, "cells.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            ["task", "action_space", "hand", "control", "action_dim", "seeds", "reached_50", "curve_metric"]
            + [f"{k}_{p}" for k in CELL_FIELDS for p in ("mean", "low", "high")]
        )
        for c, st in zip(data["cells"], stats, strict=False):
            w.writerow(
                [
                    c["task_name"],
                    c["space"],
                    c["hand"],
                    c["control"],
                    st["action_dim"],
                    st["seeds"],
                    st["reached_50"],
                    st["curve_key"],
                ]
                + [v for k in CELL_FIELDS for v in st[k]]
            )
    with open(os.path.join(out, "runs.csv"), "w", newline="") as f:
        w = csv.writer(f)
        keys = [
            "final_success",
            "success_auc",
            "steps_to_50",
            "reached_50",
            "final_metric",
            "wall_time_s",
            "env_steps_per_s",
            "timesteps",
        ]
        w.writerow(["task", "action_space", "seed", "commit"] + keys)
        for c in data["cells"]:
            for r in c["runs"]:
                w.writerow(
                    [
                        c["task_name"],
                        c["space"],
                        r["meta"].get("seed", os.path.basename(r["run_dir"])[1:]),
                        (r["meta"].get("git") or {}).get("commit"),
                    ]
                    + [r[k] for k in keys]
                )
    figs = plot_curves(data, out) + [plot_aggregates(data, stats, out)]
    for task, sc in scores.items():
        figs.append(rliable_stats.profile_figure(task, sc, os.path.join(out, f"profile_{task}.png")))
    return {
        "report": os.path.join(out, "report.md"),
        "cells_csv": os.path.join(out, "cells.csv"),
        "runs_csv": os.path.join(out, "runs.csv"),
        "figures": figs,
        "markdown": md,
        "cells": [(c["task_name"], c["space"]) for c in data["cells"]],
        "stats": stats,
        "rliable": rl,
        "missing": [(c["task_name"], c["space"]) for c in data["missing"]],
    }
