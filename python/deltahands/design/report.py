"""The outputs of a design study under DIR: ``pareto.json``, ``designs/*.toml``,
``pareto.png`` and ``report.md`` (with ``recheck.json``'s answer when it exists)."""

from __future__ import annotations

import collections
import json
import os

import numpy as np

from .._native import HandSpec
from . import objectives as obj

READING = (
    "A design is Pareto-optimal when no evaluated design is at least as good on every objective and better on "
    "one. `pareto.png` plots the front on pairs of objectives (grey: every evaluated design; blue: the front; "
    "stars: the paper's hands); a design that looks dominated in one panel may be better on an objective not "
    "shown. The grasp objectives are estimates from the study's samples (every design sees the same random "
    "streams); the workspace, the force and the actuator count are exact. docs/design.md explains each objective."
)
NOTE_REFERENCES = "paper-12, paper-9 and paper-5 on the same objectives, samples and seed"


def _trial_states(study):
    import optuna

    S = optuna.trial.TrialState
    trials = study.get_trials(deepcopy=False)
    by = collections.Counter(t.state for t in trials)
    counts = {
        "complete": by[S.COMPLETE],
        "pruned": by[S.PRUNED],
        "failed": by[S.FAIL],
        "running": by[S.RUNNING] + by[S.WAITING],
    }
    reasons = collections.Counter(t.user_attrs.get("pruned_reason", "unknown") for t in trials if t.state == S.PRUNED)
    complete = [t for t in trials if t.state == S.COMPLETE]
    return counts, dict(reasons.most_common()), complete


def design_key(trial) -> str:
    """A design's identity: its spec without the name line (trials are named by number)."""
    return trial.user_attrs["toml"].split("\n", 1)[1]


def collect(study, url: str) -> dict:
    """The content of ``pareto.json`` (without writing anything)."""
    from .names import design_name, redact

    s = study.user_attrs["settings"]
    names = s["objectives"]
    counts, reasons, complete = _trial_states(study)
    refs = {k: v["objectives"] for k, v in study.user_attrs.get("references", {}).items()}
    front = sorted(study.best_trials if complete else [], key=lambda t: (t.values[0], t.number))
    # NSGA-II can breed a child equal to a parent (every gene from one, no mutation): the
    # same design, the same values. The front lists it once, with the trials that repeat it.
    repeats: dict = {}
    for t in front:
        repeats.setdefault(design_key(t), []).append(t.number)
    front = [t for t in front if repeats[design_key(t)][0] == t.number]
    entries = []
    for t in front:
        values = dict(zip(names, t.values, strict=False))
        name = design_name(t.number)
        entries.append(
            {
                "name": name,
                "trial": t.number,
                "toml": f"designs/{name}.toml",
                "actuators": HandSpec.from_toml(t.user_attrs["toml"]).num_actuators,
                "fingers": t.user_attrs.get("fingers"),
                "coupling": t.params.get("coupling", None),
                "objectives": values,
                "dominates": [r for r, rv in refs.items() if obj.dominates(values, rv, names)],
                "repeated_by": repeats[design_key(t)][1:],
            }
        )
    seconds = [
        t.user_attrs["seconds"]["trial"]
        for t in complete
        if "seconds" in t.user_attrs and "repeat_of" not in t.user_attrs
    ]
    return {
        "study": study.study_name,
        "storage": redact(url),
        "samples": s["samples"],
        "seed": s["seed"],
        "objectives": [
            {"name": n, "direction": obj.OBJECTIVES[n].direction, "unit": obj.OBJECTIVES[n].unit} for n in names
        ],
        "trials": counts,
        "pruned_reasons": reasons,
        "trial_seconds": {"mean": float(np.mean(seconds)), "median": float(np.median(seconds))} if seconds else None,
        "references": refs,
        "front": entries,
        "dominating": {r: [e["name"] for e in entries if r in e["dominates"]] for r in refs},
    }


def write(study, out: str, url: str) -> dict:
    """Write every output; returns pareto.json's content."""
    # A journal under DIR is named relative to it, so that the outputs do not carry a path
    # of the machine they were made on.
    inside = "://" not in url and os.path.abspath(url).startswith(os.path.abspath(out) + os.sep)
    content = collect(study, os.path.relpath(url, out) if inside else url)
    by_number = {t.number: t for t in study.get_trials(deepcopy=False)}
    os.makedirs(os.path.join(out, "designs"), exist_ok=True)
    for e in content["front"]:
        with open(os.path.join(out, e["toml"]), "w") as f:
            f.write(by_number[e["trial"]].user_attrs["toml"])
    with open(os.path.join(out, "pareto.json"), "w") as f:
        json.dump(content, f, indent=1)
        f.write("\n")
    _, _, complete = _trial_states(study)
    plot(content, [t.values for t in complete], os.path.join(out, "pareto.png"))
    recheck = _read(os.path.join(out, "recheck.json"))
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write(markdown(content, recheck))
    return content


def _read(path):
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


PANEL_PAIRS = 6


def _pairs(n: int) -> list[tuple[int, int]]:
    """Objective 0 (actuators by default) against every other, then further pairs."""
    pairs = [(0, j) for j in range(1, n)] + [(i, j) for i in range(1, n) for j in range(i + 1, n)]
    return pairs[:PANEL_PAIRS] if n > 1 else [(0, 0)]


def plot(content: dict, all_values, path: str) -> None:
    """The front on pairs of objectives: every evaluated design in grey, the Pareto-optimal
    ones in colour, the paper's hands as labelled stars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [o["name"] for o in content["objectives"]]
    pairs = _pairs(len(names))
    cols = 3 if len(pairs) > 2 else len(pairs)
    rows = int(np.ceil(len(pairs) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.9 * rows), squeeze=False)
    allv = np.array(all_values, dtype=float).reshape(-1, len(names))
    front = np.array([[e["objectives"][n] for n in names] for e in content["front"]], dtype=float).reshape(
        -1, len(names)
    )
    marks = {"paper-12": ("*", "tab:red"), "paper-9": ("*", "tab:purple"), "paper-5": ("*", "tab:green")}
    for ax, (i, j) in zip(axes.flat, pairs, strict=False):
        ax.scatter(allv[:, i], allv[:, j], s=8, c="0.75", label="evaluated designs")
        if len(front):
            ax.scatter(front[:, i], front[:, j], s=18, c="tab:blue", label="Pareto-optimal")
        for r, v in content["references"].items():
            m, c = marks.get(r, ("*", "k"))
            ax.scatter([v[names[i]]], [v[names[j]]], marker=m, s=160, c=c, edgecolors="k", zorder=5, label=r)
            ax.annotate(r, (v[names[i]], v[names[j]]), fontsize=7, xytext=(4, 4), textcoords="offset points")
        ax.set(xlabel=obj.OBJECTIVES[names[i]].label, ylabel=obj.OBJECTIVES[names[j]].label)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(pairs) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    t = content["trials"]
    fig.suptitle(
        f"{content['study']}: {len(front)} Pareto-optimal of {t['complete']} evaluated designs "
        f"({t['pruned']} pruned), "
        f"{content['samples']} grasps per object; stars: the paper's hands"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _fmt(n: str, v) -> str:
    if v is None:
        return "n/a"
    if n == "actuators":
        return f"{int(v)}"
    if n in ("force_closure_rate",):
        return f"{100 * v:.2f}%"
    if n == "mean_q":
        return f"{v:.4f}"
    return f"{v:.1f}" if abs(v) >= 10 else f"{v:.2f}"


def _table(names, rows) -> list[str]:
    head = "| design | fingers | coupling | " + " | ".join(obj.OBJECTIVES[n].label for n in names) + " | dominates |"
    lines = [head, "|---|---|---|" + "---:|" * len(names) + "---|"]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r.get('fingers') or ''} | {r.get('coupling') or ''} | "
            + " | ".join(_fmt(n, r["objectives"][n]) for n in names)
            + f" | {', '.join(r.get('dominates') or []) or '-'} |"
        )
    return lines


def markdown(c: dict, recheck: dict | None = None) -> str:
    names = [o["name"] for o in c["objectives"]]
    t = c["trials"]
    lines = [f"# Design study `{c['study']}`", ""]
    lines.append(
        f"Storage `{c['storage']}`; {c['samples']} grasps per object and design, seed {c['seed']}; objectives: "
        + ", ".join(f"{o['name']} ({o['direction']})" for o in c["objectives"])
        + "."
    )
    lines.append("")
    ts = c.get("trial_seconds")
    lines.append(
        f"Trials: {t['complete']} evaluated, {t['pruned']} pruned (invalid designs), {t['failed']} failed, "
        f"{t['running']} running"
        + (f"; an evaluated trial took {ts['mean']:.1f} s on average (median {ts['median']:.1f} s)." if ts else ".")
    )
    if c["pruned_reasons"]:
        lines += ["", "| why pruned | trials |", "|---|---:|"] + [
            f"| {k} | {v} |" for k, v in c["pruned_reasons"].items()
        ]
    lines += ["", f"## The paper's hands ({NOTE_REFERENCES})", ""]
    lines += _table(names, [{"name": r, "objectives": v} for r, v in c["references"].items()])
    lines += [
        "",
        f"## The Pareto front ({len(c['front'])} designs)",
        "",
        "Each design's hand spec is `designs/NAME.toml`.",
        "",
    ]
    lines += _table(names, c["front"])
    lines += ["", "## Does a design dominate the paper's hands?", ""]
    for r, ds in c["dominating"].items():
        if r == "paper-12":
            continue
        lines.append(
            f"- {r}: "
            + (
                f"{len(ds)} Pareto-optimal designs dominate it at {c['samples']} samples: {', '.join(ds)}."
                if ds
                else f"no evaluated design dominates it at {c['samples']} samples."
            )
        )
    if recheck:
        lines += [
            "",
            f"### Re-checked with {recheck['samples']} samples per object (x{recheck['factor']}), "
            f"seed {recheck['seed']}",
            "",
        ]
        lines += _table(
            names, [{"name": r, "objectives": v} for r, v in recheck["references"].items()] + recheck["designs"]
        )
        lines.append("")
        for r, v in recheck["answer"].items():
            lines.append(f"- {r}: {v}")
    lines += [
        "",
        "## How to read it",
        "",
        READING,
    ]
    return "\n".join(lines) + "\n"
