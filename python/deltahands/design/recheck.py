"""Re-check the answer to "does a design dominate paper-9 or paper-5?" with more samples.

The grasp objectives of a study are estimates from ``samples`` grasps per object; the
workspace, the force and the actuator count are exact. A design that dominates a paper
hand at the study's samples is re-evaluated, with the paper hands, at ``factor`` times as
many (the same seed, so the first draws are the study's: the estimate is extended, not
replaced). When no design dominates one, the closest ones (fewest objectives worse, then
the smallest relative shortfall) are re-checked instead, which is the evidence for "none".
"""

from __future__ import annotations

import json
import os

from .._native import HandSpec
from . import objectives as obj
from . import report
from .study import DEFAULT_STUDY, describe, open_storage, redact, storage_url

TARGETS = ("paper-9", "paper-5")


def _shortfall(values: dict, ref: dict, names) -> tuple[int, float]:
    """(objectives worse than ``ref``, their summed relative shortfall)."""
    worse, gap = 0, 0.0
    for n in names:
        sign = -1.0 if obj.OBJECTIVES[n].direction == "minimize" else 1.0
        d = sign * (values[n] - ref[n])
        if d < 0:
            worse += 1
            gap += -d / max(abs(ref[n]), 1e-12)
    return worse, gap


def _margin(values: dict, ref: dict) -> float:
    """The smallest relative lead on the noisy (grasp) objectives: the most robust first."""
    keys = [n for n in ("force_closure_rate", "mean_q") if n in ref]
    return min(((values[n] - ref[n]) / max(abs(ref[n]), 1e-12) for n in keys), default=0.0)


def candidates(content: dict, per_target: int = 4) -> dict:
    """Per paper hand: the front designs to re-check and why."""
    names = [o["name"] for o in content["objectives"]]
    out = {}
    for r in TARGETS:
        ref = content["references"].get(r)
        if ref is None:
            continue
        dom = [e for e in content["front"] if r in e["dominates"]]
        if dom:
            dom.sort(key=lambda e: -_margin(e["objectives"], ref))
            out[r] = {
                "kind": "dominating",
                "designs": [e["name"] for e in dom[:per_target]],
                "dominating_at_study_samples": len(dom),
            }
        else:
            near = [e for e in content["front"] if e["actuators"] <= ref.get("actuators", 1e9)]
            near.sort(key=lambda e: _shortfall(e["objectives"], ref, names))
            out[r] = {
                "kind": "closest",
                "designs": [e["name"] for e in near[:per_target]],
                "dominating_at_study_samples": 0,
            }
    return out


def recheck(
    out: str,
    factor: int = 10,
    storage: str | None = None,
    study_name: str | None = None,
    per_target: int = 4,
    log=print,
) -> dict:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    url = storage_url(storage, out)
    study = optuna.load_study(storage=open_storage(url), study_name=study_name or DEFAULT_STUDY)
    content = report.collect(study, url)
    names = [o["name"] for o in content["objectives"]]
    samples, seed = content["samples"] * factor, content["seed"]
    picks = candidates(content, per_target)
    tomls = {
        e["name"]: t.user_attrs["toml"]
        for t in study.get_trials(deepcopy=False)
        for e in content["front"]
        if e["trial"] == t.number
    }
    wanted = list(dict.fromkeys(d for p in picks.values() for d in p["designs"]))
    refs = {}
    for r in ("paper-12",) + TARGETS:
        refs[r], _ = obj.evaluate(HandSpec.preset(r), names, samples, seed)
        if log:
            log(f"recheck {r} at {samples} samples: {describe(refs[r])}")
    designs = []
    for d in wanted:
        values, _ = obj.evaluate(HandSpec.from_toml(tomls[d]), names, samples, seed)
        entry = next(e for e in content["front"] if e["name"] == d)
        designs.append(
            {
                "name": d,
                "fingers": entry["fingers"],
                "coupling": entry["coupling"],
                "objectives": values,
                "study_objectives": entry["objectives"],
                "dominates": [r for r in TARGETS if obj.dominates(values, refs[r], names)],
            }
        )
        if log:
            log(f"recheck {d} at {samples} samples: {describe(values)}; dominates {designs[-1]['dominates'] or 'none'}")
    answer = {}
    for r, p in picks.items():
        held = [d["name"] for d in designs if d["name"] in p["designs"] and r in d["dominates"]]
        if p["kind"] == "dominating":
            answer[r] = (
                f"{p['dominating_at_study_samples']} front designs dominate it at {content['samples']} samples; "
                "of the "
                f"{len(p['designs'])} re-checked, {len(held)} still dominate at {samples}: {', '.join(held) or 'none'}"
            )
        else:
            worst = [
                f"{d['name']} ({_shortfall(d['objectives'], refs[r], names)[0]} objectives worse)"
                for d in designs
                if d["name"] in p["designs"]
            ]
            answer[r] = (
                f"no design dominates it at {content['samples']} samples; the closest, re-checked at {samples}: "
                + ", ".join(worst)
                + (f"; dominating at {samples}: {', '.join(held)}" if held else "")
            )
    result = {
        "study": content["study"],
        "storage": redact(url) if "://" in url else os.path.relpath(url, out),
        "factor": factor,
        "samples": samples,
        "seed": seed,
        "objectives": names,
        "candidates": picks,
        "references": refs,
        "designs": designs,
        "answer": answer,
    }
    with open(os.path.join(out, "recheck.json"), "w") as f:
        json.dump(result, f, indent=1)
        f.write("\n")
    report.write(study, out, url)
    return result
