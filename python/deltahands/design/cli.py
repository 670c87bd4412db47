"""The ``deltahands design`` subcommand: its options and what it prints."""

from __future__ import annotations

import argparse
import json
import sys

HELP = """Search the hand design space for Pareto-optimal hands (Optuna NSGA-II or TPE).

Each trial draws a design from SPACE (default: the shipped default_space.yaml), validates
its hand spec like `HandSpec.from_toml` (invalid designs are pruned, their reasons counted)
and computes its objectives with the code of `deltahands grasp` (--samples grasps per YCB
object, --seed), `deltahands workspace` and `deltahands characterize forces`. It writes
DIR/pareto.json, DIR/designs/*.toml, DIR/pareto.png and DIR/report.md, with the paper's
hands on the same objectives. The study lives in DIR/study.journal (or --storage): a rerun
resumes it, and --trials counts the trials already finished. --storage postgresql://...
runs one study from several machines (docs/design.md)."""


def add_parser(sub) -> argparse.ArgumentParser:
    d = sub.add_parser(
        "design",
        help="search hand designs for Pareto-optimal hands (Optuna; docs/design.md)",
        description=HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    d.add_argument("space", nargs="?", help="design space YAML (default: the shipped default space)")
    d.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (and the default storage, DIR/study.journal)"
    )
    d.add_argument(
        "--trials",
        type=int,
        default=100,
        help="finished trials (evaluated + pruned) to reach, counting earlier runs (default 100)",
    )
    d.add_argument("--samples", type=int, default=1000, help="grasps per object and design (default 1000)")
    d.add_argument("--seed", type=int, default=0, help="seed of the sampler and of the grasp draws (default 0)")
    d.add_argument(
        "--storage",
        metavar="URL",
        help="Optuna storage: a journal file path, sqlite:///FILE, postgresql://USER:PASS@HOST/DB",
    )
    d.add_argument("--study", metavar="NAME", help="study name in the storage (default deltahands-design)")
    d.add_argument("--workers", type=int, default=1, metavar="W", help="worker processes on this machine (default 1)")
    d.add_argument("--json", action="store_true", help="print pareto.json's content as one line (logs go to stderr)")
    d.add_argument(
        "--recheck",
        type=int,
        metavar="FACTOR",
        help="then re-check the designs that dominate paper-9 or paper-5 (or the closest) with FACTOR x --samples",
    )
    d.add_argument(
        "--train-top",
        type=int,
        metavar="K",
        help="then train the top K designs on --task beside paper-9 and paper-5 (benchmark harness)",
    )
    d.add_argument("--task", help="the task of --train-top (cube, cap, ...)")
    d.add_argument("--max-actuators", type=int, help="--train-top: only designs with at most this many actuators")
    return d


def main(args) -> int:
    from ..errors import ConfigError
    from .space import load_space
    from .study import run

    space = load_space(args.space)
    log = lambda s: print(s, file=sys.stderr, flush=True)
    r = run(space, args.out, args.trials, args.samples, args.seed, args.storage, args.study, args.workers, log=log)
    if args.recheck:
        from .recheck import recheck

        rc = recheck(args.out, args.recheck, args.storage, args.study, log=log)
        with open(f"{args.out}/pareto.json") as f:
            r = json.load(f)
        for k, v in rc["answer"].items():
            log(f"{k}: {v}")
    if args.train_top:
        if not args.task:
            raise ConfigError("--train-top needs --task")
        from .suite import train_top

        train_top(args.out, args.train_top, args.task, args.max_actuators)
    if args.json:
        print(json.dumps({k: v for k, v in r.items() if k not in ("wall_time_s", "new_trials")}))
        return 0
    t = r["trials"]
    print(
        f"{t['complete']} evaluated, {t['pruned']} pruned, {t['failed']} failed; "
        f"{len(r['front'])} Pareto-optimal designs"
    )
    for why, n in r["pruned_reasons"].items():
        print(f"  pruned {n}: {why}")
    for ref, ds in r["dominating"].items():
        print(f"dominating {ref}: {', '.join(ds) or 'none'}")
    print(f"results: {args.out}/pareto.json, pareto.png, report.md, designs/")
    return 0
