"""The ``deltahands`` command line."""

from __future__ import annotations

import argparse
import os
import sys

from .errors import DeltaHandsError
from .hands import DEFAULT_HAND


def _workspace(args) -> int:
    from .hands import resolve_hand
    from .workspace import hand_extents, plot_hand, plot_sweep, sweep_extents

    if args.sweep:
        print("one finger, D_e = 6 mm, stroke = 20 mm: workspace x, y, z (mm)")
        for db, dl, size in sweep_extents():
            print(f"D_b = {db * 1e3:.0f} mm, D_l = {dl * 1e3:.0f} mm: {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} mm")
        if args.plot:
            plot_sweep(args.plot)
            print(f"plot: {args.plot}")
        return 0
    hand = resolve_hand(args.hand)
    ext = hand_extents(hand, args.resolution)
    print(f"hand {hand.name}: {hand.num_fingers} fingers, {hand.num_actuators} actuators")
    for k, s in enumerate(ext["finger"]):
        print(f"finger {k} workspace: {s[0]:.1f} x {s[1]:.1f} x {s[2]:.1f} mm (x, y, z in the finger frame)")
    h = ext["hand"]
    print(f"hand workspace along x, y, z: {h[0]:.1f} x {h[1]:.1f} x {h[2]:.1f} mm")
    dirs = sorted({round(float(d), 1) for d in ext["directions"]})
    print("hand workspace along the finger directions: " + " x ".join(f"{d:.1f}" for d in dirs) + " mm")
    if args.plot:
        plot_hand(hand, args.plot)
        print(f"plot: {args.plot}")
    return 0


def _characterize(args) -> int:
    from . import characterize
    from .hands import resolve_hand

    hand = resolve_hand(args.hand)
    fn = {"forces": characterize.forces, "kinematics": characterize.kinematics, "workspace": characterize.workspace}[
        args.experiment
    ]
    kwargs = {"plot_dir": args.plot_dir}
    if args.grid is not None:
        kwargs["grid"] = args.grid
    fn(hand, **kwargs)
    if args.plot_dir:
        print(f"plots: {args.plot_dir}")
    return 0


def _steps(text: str) -> int:
    """An env-step count as people type it: 100000, 1e5, 100_000 (an integer >= 1)."""
    try:
        v = float(text.replace("_", "")) if any(c in text for c in "eE.") else int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer >= 1 (1000000, 1e6 or 1_000_000), got {text!r}"
        ) from None
    if v != int(v) or v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 (1000000, 1e6 or 1_000_000), got {text!r}")
    return int(v)


def _seed(text: str) -> int:
    try:
        v = int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


def _train(args) -> int:
    from .hands import hand_label
    from .training.train import Interrupted, load_config, train

    if args.backend != "rllib" and (args.address is not None or args.num_env_runners != 0):
        raise SystemExit("deltahands train: --address and --num-env-runners need --backend rllib")
    if args.resume and args.backend == "rllib":
        raise SystemExit(
            "deltahands train: --resume continues an SB3 run; an RLlib run's checkpoint/ is restored with "
            "Algorithm.from_checkpoint (docs/rllib.md)"
        )
    if args.resume:
        from .training.runs import read_config

        cfg = read_config(args.resume)
        print(
            f"resuming {args.resume}: {cfg['env_id']} ({cfg['env']['hand']}, {cfg['env']['control']}), "
            f"{cfg['total_timesteps']} env steps"
        )
        try:
            s = train(
                cfg,
                args.resume,
                progress_bar=not args.no_progress,
                resume=True,
                log=print,
                keep_checkpoint=args.keep_checkpoint,
                checkpoint_step=args.checkpoint_step,
            )
        except Interrupted as e:
            print(f"deltahands train: {e}")
            return 130
        return _report_training(cfg, args.resume, s)
    overrides = {}
    if args.hand:
        overrides["env.hand"] = args.hand
    if args.control:
        overrides["env.control"] = args.control
    if args.timesteps is not None:
        overrides["total_timesteps"] = args.timesteps
    if args.seed is not None:
        overrides["seed"] = args.seed
    for kv in args.set or []:
        if "=" not in kv:
            raise SystemExit(f"deltahands train: --set expects KEY=VALUE, got {kv!r}")
        from .training.config import parse_yaml

        k, v = kv.split("=", 1)
        overrides[k] = parse_yaml(v, f"--set {k}")
    cfg = load_config(args.config, overrides, task=args.task)
    suffix = "-rllib" if args.backend == "rllib" else ""
    env, control = cfg["env"], cfg["env"]["control"].replace(":", "_")
    name = f"{cfg['env_id'].split('/')[-1]}-{hand_label(env['hand'])}-{control}-s{cfg['seed']}{suffix}"
    run_dir = args.run_dir or os.path.join("runs", name)
    print(
        f"training PPO on {cfg['env_id']} ({cfg['env']['hand']}, {cfg['env']['control']}) for "
        f"{cfg['total_timesteps']} env steps into {run_dir}"
    )
    if args.backend == "rllib":  # Ray RLlib (docs/rllib.md)
        from .training import rllib

        if os.path.isfile(os.path.join(run_dir, "summary.json")) and not args.force:
            raise SystemExit(
                f"deltahands train: {run_dir!r} holds a finished run (summary.json); pass --force to replace it"
            )

        s = rllib.train(
            cfg, run_dir, address=args.address, num_env_runners=args.num_env_runners, progress_bar=not args.no_progress
        )
        return _report_training(cfg, run_dir, s)
    try:
        s = train(
            cfg,
            run_dir,
            progress_bar=not args.no_progress,
            log=print,
            force=args.force,
            keep_checkpoint=args.keep_checkpoint,
        )
    except Interrupted as e:
        print(f"deltahands train: {e}")
        return 130
    return _report_training(cfg, run_dir, s)


def _report_training(cfg, run_dir, s) -> int:
    from . import tasks

    print(f"success rate on {s['eval_episodes']} held-out episodes: {100 * s['success_rate']:.0f}%")
    print(tasks.get(cfg["env_id"]).describe(s))
    print(f"env steps/s: {s['env_steps_per_s']:.0f}, wall time: {s['wall_time_s'] / 60:.1f} min")
    print(
        f"learning curve: {os.path.join(run_dir, 'learning_curve.png')}; replay: deltahands enjoy {run_dir} "
        "--gif replay.gif"
    )
    return 0


def _evaluate(args) -> int:
    import json

    from . import tasks
    from .training.runs import evaluate_run

    r = evaluate_run(
        args.run_dir,
        episodes=args.episodes,
        seed=args.seed,
        deterministic=not args.stochastic,
        trust_pickles=args.trust_pickles,
    )
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"{r['env_id']} ({r['hand']}, {r['control']}), {r['episodes']} episodes seeded {r['seed']} to "
        f"{r['seed'] + r['episodes'] - 1}, {'deterministic' if r['deterministic'] else 'stochastic'} policy"
    )
    entry = tasks.get(r["env_id"])
    print(f"success rate: {100 * r['success_rate']:.1f}%, mean return {r['mean_return']:.2f}")
    # The task's own line, as deltahands train prints it (mm and degrees; --json keeps SI).
    print(entry.describe(entry.summary(r["metrics"])))
    if r["ever"]:
        print(
            "episodes in which a flag was ever true: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["ever"].items())
        )
    return 0


def _datasets(args) -> int:
    import json

    from .training.demos import record
    from .training.train import load_config

    cfg = load_config(args.config, {}, task=args.task)
    env = {k: v for k, v in cfg.get("env", {}).items() if k not in ("hand", "control", "num_threads")}
    s = record(
        args.task if args.config is None else cfg["env_id"],
        hand=args.hand,
        control=args.control,
        episodes=args.episodes,
        out=args.out,
        seed=args.seed,
        env_kwargs=env,
        noise=args.noise,
        progress=not args.no_progress,
    )
    print(json.dumps(s, indent=2))
    return 0


def _enjoy(args) -> int:
    from .training.enjoy import enjoy

    enjoy(
        args.run_dir,
        episodes=args.episodes,
        gif=args.gif,
        mp4=args.mp4,
        seed=args.seed,
        trust_pickles=args.trust_pickles,
    )
    return 0


def _benchmark(args) -> int:
    from .training.benchmark import run_suite

    out = args.out
    if out is None:
        from .training.benchmark import load_suite

        out = os.path.join("runs", f"benchmark_{load_suite(args.suite)['name']}")
    r = run_suite(
        args.suite,
        out,
        tasks=args.tasks,
        spaces=args.spaces,
        progress=not args.no_progress,
        random_actions=not args.no_random_actions,
        allow_dirty=args.allow_dirty,
    )
    print(
        f"trained {len(r['trained'])} runs, {len(r['skipped'])} were finished before, {len(r['failed'])} failed; "
        f"results in {out}"
    )
    for task, why in r["skipped_tasks"].items():
        print(f"skipped task {task!r}: {why}")
    for key, why in r["failed"].items():
        print(f"failed run {key}: {why}")
    if not args.no_report and (r["trained"] or r["skipped"]):
        from .training.report import write_report

        rep = write_report(out)
        print(f"report: {rep['report']}")
    return 1 if r["failed"] else 0


def _report(args) -> int:
    from .training.report import write_report

    rep = write_report(args.results_dir, args.out)
    print(rep["markdown"].split("\n## How to read it")[0])
    print(f"report: {rep['report']}; figures: {', '.join(rep['figures'])}")
    if rep["missing"]:
        print("cells with no finished run yet: " + ", ".join(f"{t} {s}" for t, s in rep["missing"]))
    return 0


def _grasp(args) -> int:
    from . import grasp

    hands = args.hands or list(grasp.PAPER_HANDS)
    # The default is the grasp crate's own (one owner), filled in so that --json records it.
    rng = grasp.DEFAULTS["actuator_range"] if args.actuator_range is None else args.actuator_range * 1e-3
    params = {"actuator_range": rng}
    print(
        f"grasp evaluation: {len(hands)} hands x {len(args.objects or grasp.objects())} objects x {args.samples} "
        f"samples, seed {args.seed}"
    )
    r = grasp.table(hands, args.objects, args.samples, args.seed, progress=not args.no_progress, **params)
    print(grasp.markdown(r))
    for line in grasp.summary_lines(r):
        print(line)
    print(f"wall time: {r['wall_time_s']:.1f} s on {r['threads']} threads")
    if args.json:
        grasp.write_json(r, args.json)
        print(f"json: {args.json}")
    if args.plot:
        grasp.plot(r, args.plot)
        print(f"plot: {args.plot}")
    return 0


def _export(args) -> int:
    from .export import export

    paths = export(args.hand, args.format, args.out, base=args.base)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _design(args) -> int:
    from .design.cli import main as design_main

    return design_main(args)


def build_parser() -> argparse.ArgumentParser:
    from . import tasks

    task_names = tasks.names()
    from . import __version__

    p = argparse.ArgumentParser(prog="deltahands", description="DeltaHands gym tools")
    p.add_argument("--version", action="version", version=f"deltahands {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    _add_workspace(sub)
    _add_characterize(sub)
    _add_train(sub, task_names)
    _add_evaluate(sub)
    _add_datasets(sub, task_names)
    _add_benchmark(sub, task_names)
    _add_report(sub)
    _add_grasp(sub)
    _add_enjoy(sub)
    _add_export(sub)
    _add_view(sub)
    _add_design(sub)
    return p


def _add_workspace(sub) -> None:
    w = sub.add_parser("workspace", help="print and plot a hand's fingertip workspace")
    w.add_argument("--hand", default=DEFAULT_HAND, help=f"preset name or TOML path (default {DEFAULT_HAND})")
    w.add_argument("--plot", help="write a PNG of the top and side views here")
    w.add_argument("--resolution", type=int, default=41, help="samples per actuator (default 41)")
    w.add_argument("--sweep", action="store_true", help="one finger over D_b in {15,20,25} mm and D_l in {35,45,55} mm")
    w.set_defaults(func=_workspace)


def _add_characterize(sub) -> None:
    c = sub.add_parser("characterize", help="run the paper's characterisation experiments in simulation")
    c.add_argument(
        "experiment",
        choices=["forces", "kinematics", "workspace"],
        help="forces (normal, lateral, buckling), kinematics (tracking under load) or workspace (its extents)",
    )
    c.add_argument(
        "--hand",
        default=DEFAULT_HAND,
        help=f"preset name or TOML path (default {DEFAULT_HAND}); finger 0's geometry is tested",
    )
    c.add_argument("--plot-dir", help="save PNG figures here")
    c.add_argument("--grid", type=int, help="actuation grid points per axis (default 5, the paper's grid)")
    c.set_defaults(func=_characterize)


def _add_train(sub, task_names) -> None:
    t = sub.add_parser(
        "train", help="train PPO (stable-baselines3, or Ray RLlib with --backend rllib) on a DeltaHands env"
    )
    t.add_argument(
        "--task",
        default="cube",
        choices=task_names,
        help="the task whose shipped config to use (default cube); ignored with --config",
    )
    t.add_argument("--config", help="YAML config (default: the shipped config of --task)")
    t.add_argument("--hand", help="override env.hand (preset or TOML path)")
    t.add_argument("--control", help="override env.control (actuators, fingertips, synergy:<name>)")
    t.add_argument(
        "--timesteps", type=_steps, help="override total_timesteps: an integer >= 1 (1000000, 1e6 and 1_000_000 alike)"
    )
    t.add_argument("--seed", type=_seed, help="override seed (an integer >= 0)")
    t.add_argument(
        "--force", action="store_true", help="replace a finished run in the run directory (its files are removed)"
    )
    t.add_argument(
        "--checkpoint-step",
        type=int,
        metavar="STEP",
        help="with --resume: resume from this step's checkpoint (when the latest is torn, its error names the last "
        "good one)",
    )
    t.add_argument(
        "--keep-checkpoint",
        action="store_true",
        help="keep checkpoint/ after the final model is written (default: removed)",
    )
    t.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override any config key, e.g. ppo.learning_rate=1e-4"
    )
    t.add_argument("--run-dir", help="output directory (default runs/<task>-<hand>-<control>-s<seed>)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue an interrupted run from its checkpoint (its own config; the other options are ignored)",
    )
    t.add_argument(
        "--backend",
        default="sb3",
        choices=["sb3", "rllib"],
        help="stable-baselines3 on this machine (default) or Ray RLlib on a Ray cluster (the [rllib] extra; "
        "docs/rllib.md)",
    )
    t.add_argument(
        "--address",
        help="rllib: the Ray cluster to use (auto, HOST:PORT or ray://HOST:10001; default: start a local one)",
    )
    t.add_argument(
        "--num-env-runners",
        type=int,
        default=0,
        metavar="K",
        help="rllib: remote env runners, 1 CPU each, sharing the config's num_envs (default 0: the driver samples)",
    )
    t.set_defaults(func=_train)


def _add_evaluate(sub) -> None:
    v = sub.add_parser(
        "evaluate",
        help="run a trained policy on seeded held-out episodes and print its success rate, return and metrics",
    )
    v.add_argument("run_dir", help="a run directory of deltahands train or of a benchmark run")
    v.add_argument("--episodes", type=int, default=100, help="episodes, one per seed (default 100)")
    v.add_argument(
        "--seed",
        type=int,
        default=1_000_000,
        help="seed of the first episode (default 1000000, the held-out seeds of training)",
    )
    v.add_argument("--stochastic", action="store_true", help="sample actions instead of the deterministic policy")
    v.add_argument("--json", action="store_true", help="print one line of JSON")
    v.add_argument(
        "--trust-pickles",
        action="store_true",
        help="load an RLlib run's checkpoint, which RLlib unpickles (it can run code): only for runs you trust",
    )
    v.set_defaults(func=_evaluate)


def _add_datasets(sub, task_names) -> None:
    ds = sub.add_parser("datasets", help="demonstration datasets (Minari) of the scripted policies")
    dsub = ds.add_subparsers(dest="datasets_command", required=True)
    rec = dsub.add_parser("record", help="record scripted episodes in a task's action space")
    rec.add_argument(
        "--task", default="cube", choices=task_names, help="the task whose scripted policy records (default cube)"
    )
    rec.add_argument("--hand", default=DEFAULT_HAND, help=f"preset name or TOML path (default {DEFAULT_HAND})")
    rec.add_argument(
        "--control",
        default="actuators",
        help="actuators or synergy:<name> (the scripted targets are fitted by the latent)",
    )
    rec.add_argument("--episodes", type=int, default=100, help="episodes to record, one per seed (default 100)")
    rec.add_argument(
        "--out",
        default="datasets",
        help="datasets root (default datasets/); the dataset is OUT/deltahands/<task>-<hand>-<control>-v0",
    )
    rec.add_argument("--seed", type=int, default=2_000_000, help="seed of the first episode")
    rec.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="std of Gaussian noise on the executed actions (DART); labels stay the teacher's",
    )
    rec.add_argument(
        "--config", help="training config whose env arguments the demos use (default: the task's shipped config)"
    )
    rec.add_argument("--no-progress", action="store_true", help="no progress bar")
    rec.set_defaults(func=_datasets)


def _add_benchmark(sub, task_names) -> None:
    b = sub.add_parser(
        "benchmark", help="run a suite of PPO runs (tasks x action spaces x seeds), resuming where it stopped"
    )
    b.add_argument("suite", help="suite YAML (training/suites/paper.yaml) or a name in training/suites/ (smoke, paper)")
    b.add_argument(
        "--out", help="results directory (default runs/benchmark_<suite name>); finished runs in it are skipped"
    )
    b.add_argument(
        "--tasks", nargs="+", metavar="TASK", help=f"run only these tasks of the suite ({' '.join(task_names)})"
    )
    b.add_argument(
        "--spaces",
        nargs="+",
        metavar="SPACE",
        help="run only these action spaces (row names, e.g. paper-5 synergy:square)",
    )
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--no-random-actions", action="store_true", help="skip the training-free random-action measure")
    b.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    b.add_argument(
        "--allow-dirty",
        action="store_true",
        help="run a committed suite from a tree with uncommitted changes to crates/, python/ or its configs "
        "(an experiment: its runs are marked dirty in the report)",
    )
    b.set_defaults(func=_benchmark)


def _add_report(sub) -> None:
    r = sub.add_parser("report", help="the Markdown table and PNG figures of a benchmark results directory")
    r.add_argument("results_dir", help="a results directory of deltahands benchmark")
    r.add_argument("--out", help="output directory (default RESULTS_DIR/report)")
    r.set_defaults(func=_report)


def _add_grasp(sub) -> None:
    from . import grasp

    g = sub.add_parser("grasp", help="the paper's grasp evaluation (Table I): force closures and Q_LRW on YCB objects")
    g.add_argument(
        "--hands",
        nargs="+",
        metavar="HAND",
        help="presets or TOML paths, optionally HAND:synergy:NAME to sample a synergy's latents (default "
        "paper-5 paper-9 paper-12)",
    )
    g.add_argument(
        "--objects", nargs="+", metavar="YCB_ID", help="YCB ids or their numbers, e.g. 005 013 (default all 12)"
    )
    g.add_argument(
        "--samples", type=int, default=20_000, help="grasps per object and hand (default 20000, the paper's)"
    )
    g.add_argument("--seed", type=int, default=0, help="seed of the grasp sampling (default 0)")
    g.add_argument(
        "--actuator-range",
        type=float,
        default=None,
        help="half-width of each actuator's draw around the pre-grasp, mm (default "
        f"{grasp.DEFAULTS['actuator_range'] * 1e3:g}, the grasp crate's)",
    )
    g.add_argument("--json", help="write the results here")
    g.add_argument("--plot", help="write a grouped bar figure (PNG) here")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.set_defaults(func=_grasp)


def _add_enjoy(sub) -> None:
    e = sub.add_parser("enjoy", help="replay a trained policy, optionally to a GIF or MP4")
    e.add_argument("run_dir", help="a run directory of deltahands train or of a benchmark run")
    e.add_argument("--episodes", type=int, default=3, help="episodes to replay (default 3)")
    e.add_argument("--gif", help="write the frames to this GIF")
    e.add_argument("--mp4", help="write the frames to this MP4 (needs imageio[ffmpeg])")
    e.add_argument(
        "--trust-pickles",
        action="store_true",
        help="load an RLlib run's checkpoint, which RLlib unpickles (it can run code): only for runs you trust",
    )
    e.add_argument("--seed", type=int, default=2_000_000, help="seed of the first episode (default 2000000)")
    e.set_defaults(func=_enjoy)


def _add_export(sub) -> None:
    x = sub.add_parser("export", help="write a hand as an MJCF (MuJoCo) or URDF model (docs/export.md)")
    x.add_argument("--hand", default=DEFAULT_HAND, help=f"preset name or TOML path (default {DEFAULT_HAND})")
    x.add_argument("--format", required=True, help="mjcf or urdf (urdf also writes FILE's .loops.json sidecar)")
    x.add_argument("--out", required=True, metavar="FILE", help="the file to write")
    x.add_argument("--base", default="fixed", help="fixed (welded at the mount pose, default) or free")
    x.set_defaults(func=_export)


def _add_view(sub) -> None:
    from .viewer import add_arguments

    add_arguments(sub.add_parser("view", help="a live 3D view in the browser: watch, teleoperate, record demos"))


def _add_design(sub) -> None:
    from .design.cli import add_parser as add_design_parser

    add_design_parser(sub).set_defaults(func=_design)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except DeltaHandsError as exc:
        print(f"deltahands: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
