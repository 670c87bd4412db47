"""The 2-worker speed-up of `deltahands design` on this machine, on the same designs.

    PYTHONPATH=python python training/results/design/speedup.py [--designs 24] [--samples 1000]

Takes every k-th evaluated design of the committed study (so the mix of finger counts is
the study's), enqueues the same designs into two fresh studies and runs them with one
worker (the grasp sampler on every core) and with two (one core each), timing only the
trials. Writes speedup.json next to this file.
"""

import argparse
import json
import os
import tempfile

import optuna

from deltahands.design.space import load_space
from deltahands.design.study import open_storage, open_study, run

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--designs", type=int, default=24)
    p.add_argument("--samples", type=int, default=1000)
    a = p.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name="deltahands-design", storage=open_storage(os.path.join(HERE, "study.journal")))
    done = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    step = max(1, len(done) // a.designs)
    picked = [t.params for t in done[::step][: a.designs]]
    space = load_space(study.user_attrs["settings"]["space"])
    out = {
        "designs": len(picked),
        "samples": a.samples,
        "cpus": os.cpu_count(),
        "load_before": os.getloadavg(),
        "runs": {},
    }
    for workers in (1, 2):
        d = tempfile.mkdtemp(prefix=f"design-speedup-{workers}-")
        s = open_study(space, os.path.join(d, "study.journal"), "deltahands-design", a.samples, 0)
        for params in picked:
            s.enqueue_trial(params)
        r = run(space, d, len(picked), a.samples, 0, workers=workers, log=None)
        out["runs"][workers] = {"wall_s": r["wall_time_s"], "per_trial_s": r["wall_time_s"] / len(picked)}
        print(workers, out["runs"][workers], flush=True)
    out["speedup"] = out["runs"][1]["wall_s"] / out["runs"][2]["wall_s"]
    out["load_after"] = os.getloadavg()
    with open(os.path.join(HERE, "speedup.json"), "w") as f:
        json.dump(out, f, indent=1)
    print(f"speed-up with 2 workers: {out['speedup']:.2f}")


if __name__ == "__main__":
    main()
