"""``deltahands benchmark SUITE``: tasks x action spaces x seeds of PPO from a YAML suite.

A suite (``training/suites/paper.yaml``, ``training/suites/smoke.yaml``) lists tasks, each
with its shipped training config (the one ``deltahands train --task NAME`` uses), a step
budget, config overrides shared by all its runs (evaluation frequency; the smoke suite also
shrinks PPO) and its action spaces (``hand`` and ``control`` env arguments); seeds apply to
every cell. Every run trains with :func:`deltahands.training.train.train` (``torch.set_num_threads(1)``,
runs one after another in this process) into its own folder ``OUT/runs/TASK/SPACE/sSEED``:
``config.yaml``, ``meta.json`` (seed, git commit, package versions, machine), ``eval.csv``
(the learning curve), ``progress.csv``, ``model.zip``, ``vecnormalize.pkl`` and, last,
``summary.json``. A run is finished when its ``summary.json`` exists (and parses): a rerun
skips finished runs and restarts unfinished ones from scratch, so a killed suite resumes
where it stopped. Before training, each cell's training-free random-action measure is
written to ``OUT/random_actions/TASK/SPACE.json``.

Tasks whose env id is not registered in this install (an env still being built) or that
:mod:`deltahands.training.train` cannot train yet are skipped with the reason printed and written to
``OUT/status.json``; ``tasks=[...]`` (``--tasks``) runs a subset.
"""

from __future__ import annotations

import copy
import datetime
import json
import math
import os
import shutil
import sys
import traceback
from dataclasses import dataclass, field
from importlib import resources

import yaml

from ..errors import ArgumentError, ConfigError
from .config import check as check_train_config
from .config import read_yaml_file
from .provenance import PACKAGES, _action_dim, git_commit, machine, uncommitted_sources, versions  # noqa: F401
from .random_actions import random_action_measure, wilson  # noqa: F401
from .train import set_dotted

SUITE_KEYS = {"name", "description", "seeds", "random_actions", "tasks"}
TASK_KEYS = {"task", "name", "env_id", "config", "timesteps", "set", "seeds", "random_actions", "action_spaces"}
SPACE_KEYS = {"name", "hand", "control", "group", "env", "set"}
RANDOM_KEYS = {"samples", "sequence", "hold_steps", "seed"}
#: Defaults of the random-action measure: 256 sequences of 2 uniformly random absolute
#: actions, each held for 30 env steps (1.5 s, time for the 15 mm/s servos to get there).
RANDOM_DEFAULTS = {"samples": 256, "sequence": 2, "hold_steps": 30, "seed": 0}
#: Written into every results folder: the large binary files stay out of git.
GITIGNORE = (
    "# written by deltahands benchmark: keep the large binaries out of "
    "git\nmodel.zip\nvecnormalize.pkl\nevents.out.tfevents.*\n# the recorded demonstrations (Minari datasets, "
    "~80 MB a run) and resume checkpoints\ndemos/\ncheckpoint/\n"
)


def slug(name: str) -> str:
    """A folder name for an action space name (`synergy:circle` -> `synergy_circle`)."""
    return name.replace(":", "_").replace("/", "_").replace(" ", "_")


@dataclass
class Run:
    task: str  # the train task name (cube, cap, cloth)
    label: str  # the task's row name (CubeReposition)
    space: str  # the action space's row name (paper-9, synergy:circle)
    group: str  # what compares across tasks (synergy:circle and synergy:square are both "synergy")
    seed: int
    cfg: dict
    run_dir: str
    steps: int = 0  # env steps the run will take (the budget rounded up to whole rollouts)

    @property
    def key(self) -> str:
        return f"{self.task}/{slug(self.space)}/s{self.seed}"


@dataclass
class Plan:
    suite: dict
    out: str
    runs: list = field(default_factory=list)
    cells: list = field(default_factory=list)  # (task entry, space entry, cfg of seed 0)
    skipped: dict = field(default_factory=dict)  # task -> reason


# ---------------------------------------------------------------------------------------
# Suites


def find_suite(path: str) -> str:
    """`path` itself, or `training/suites/NAME.yaml` (from the working directory or the
    repository of this package) for a bare name such as `smoke`."""
    if os.path.isfile(path):
        return path
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    for base in (os.getcwd(), repo):
        for cand in (
            os.path.join(base, "training", "suites", path),
            os.path.join(base, "training", "suites", f"{path}.yaml"),
        ):
            if os.path.isfile(cand):
                return cand
    raise ArgumentError(f"argument `suite`: no such file {path!r} (nor training/suites/{path}.yaml)")


def _check_keys(where, d, allowed, problems):
    if not isinstance(d, dict):
        problems.append(f"{where}: expected a mapping, got {type(d).__name__}")
        return False
    for k in d:
        if k not in allowed:
            problems.append(f"{where}.{k}: unknown key; allowed: {', '.join(sorted(allowed))}")
    return True


def _fill_from_registry(t: dict) -> None:
    """A suite task's row name and env id default to its registry entry's."""
    from .. import tasks

    if t.get("task") in tasks.names():
        e = tasks.get(t["task"])
        t.setdefault("name", e.label)
        t.setdefault("env_id", e.id)
    else:
        t.setdefault("name", str(t.get("task")))
        t.setdefault("env_id", "")


def load_suite(path: str) -> dict:
    """The suite at `path`, validated (every problem reported at once, with its field)."""
    path = find_suite(path)
    suite = read_yaml_file(path, "suite")
    problems: list[str] = []
    if not _check_keys("suite", suite, SUITE_KEYS, problems):
        raise ConfigError(f"{path}: " + "; ".join(problems))
    for k in ("name", "seeds", "tasks"):
        if k not in suite:
            problems.append(f"suite.{k}: missing")
    if "name" in suite and not isinstance(suite["name"], str):
        problems.append(f"suite.name: expected a string, got {suite['name']!r}")
    seeds = suite.get("seeds", [])
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
    ):
        problems.append(f"suite.seeds: expected a non-empty list of integers, got {seeds!r}")
    _check_keys("suite.random_actions", suite.get("random_actions", {}), RANDOM_KEYS, problems)
    tasks = suite.get("tasks", [])
    if not isinstance(tasks, list) or not tasks:
        problems.append("suite.tasks: expected a non-empty list")
        tasks = []
    names = set()
    for i, t in enumerate(tasks):
        w = f"tasks[{i}]"
        if not _check_keys(w, t, TASK_KEYS, problems):
            continue
        for k in ("task", "timesteps", "action_spaces"):
            if k not in t:
                problems.append(f"{w}.{k}: missing")
        if "task" in t and not isinstance(t["task"], str):
            problems.append(f"{w}.task: expected a task name, got {t['task']!r}")
            continue
        _fill_from_registry(t)
        if t.get("task") in names:
            problems.append(f"{w}.task: {t.get('task')!r} listed twice")
        names.add(t.get("task"))
        ts = t.get("timesteps")
        if ts is not None and (not isinstance(ts, int) or isinstance(ts, bool) or ts < 1):
            problems.append(f"{w}.timesteps: expected an integer >= 1, got {ts!r}")
        if "seeds" in t and (not isinstance(t["seeds"], list) or not t["seeds"]):
            problems.append(f"{w}.seeds: expected a non-empty list of integers")
        if not isinstance(t.get("set", {}), dict):
            problems.append(f"{w}.set: expected a mapping of dotted config keys to values")
        _check_keys(f"{w}.random_actions", t.get("random_actions", {}), RANDOM_KEYS, problems)
        spaces = t.get("action_spaces", [])
        if not isinstance(spaces, list) or not spaces:
            problems.append(f"{w}.action_spaces: expected a non-empty list")
            continue
        seen = set()
        for j, s in enumerate(spaces):
            ws = f"{w}.action_spaces[{j}]"
            if not _check_keys(ws, s, SPACE_KEYS, problems):
                continue
            if "hand" not in s:
                problems.append(f"{ws}.hand: missing")
            bad = [k for k in ("name", "hand", "control", "group") if k in s and not isinstance(s[k], str)]
            for k in bad:
                problems.append(f"{ws}.{k}: expected a name, got {s[k]!r}")
            for k in ("env", "set"):
                if k in s and not isinstance(s[k], dict):
                    problems.append(f"{ws}.{k}: expected a mapping, got {s[k]!r}")
            if bad:
                continue
            n = space_name(s)
            if n in seen:
                problems.append(f"{ws}: action space {n!r} listed twice")
            seen.add(n)
    if problems:
        raise ConfigError(f"{path}: " + "; ".join(problems))
    suite["_path"] = os.path.abspath(path)
    return suite


def space_name(s: dict) -> str:
    """An action space's row name: its `name`, else the hand for actuators (a TOML hand by its
    `deltahands.hands.hand_label`: its stem and a short hash), else the control."""
    if s.get("name"):
        return str(s["name"])
    control = s.get("control", "actuators")
    if control != "actuators":
        return str(control)
    from ..hands import hand_label

    hand = s.get("hand")
    try:
        return hand_label(hand) if hand is not None else "None"
    except Exception:  # an invalid hand: the plan's own check names it
        return str(hand)


def _config_text(entry: dict, suite_path: str) -> str | None:
    """The task's training config: the file named by the suite's `config`, else the task's
    shipped one (`deltahands.tasks`); looked up in the package's configs, beside the suite,
    in training/configs or as a path."""
    from .. import tasks

    name = entry.get("config") or (tasks.get(entry["task"]).train_config if entry["task"] in tasks.names() else None)
    if name is None:
        return None
    pkg = resources.files("deltahands.configs").joinpath(name)
    if pkg.is_file():
        return pkg.read_text()
    here = os.path.dirname(suite_path)
    for cand in (name, os.path.join(here, name), os.path.join(here, "..", "configs", name)):
        if os.path.isfile(cand):
            with open(cand) as f:
                return f.read()
    return None


def _unavailable(entry: dict, suite_path: str) -> str | None:
    """Why a task cannot run in this install, or None."""
    import gymnasium as gym

    import deltahands  # noqa: F401  (registers the DeltaHands ids)

    from .. import tasks

    if entry["task"] not in tasks.names():
        return (
            f"task {entry['task']!r} is not registered in this install (deltahands.tasks has "
            f"{', '.join(tasks.names())})"
        )
    env_id = entry["env_id"]
    if env_id not in gym.registry:
        return f"{env_id} is not registered in this install (its env is not built yet?)"
    if _config_text(entry, suite_path) is None:
        return f"no training config for task {entry['task']!r} ({entry.get('config')!r})"
    return None


def run_config(entry: dict, space: dict, seed: int, suite_path: str) -> dict:
    """The config of one run: the task's shipped config, the suite's overrides, the step
    budget, the action space (env.hand, env.control, env extras, and its own dotted-key
    overrides `set`, e.g. an ablation's aids) and the seed."""
    cfg = yaml.safe_load(_config_text(entry, suite_path))
    for k, v in (entry.get("set") or {}).items():
        set_dotted(cfg, k, copy.deepcopy(v))
    cfg["total_timesteps"] = int(entry["timesteps"])
    cfg["env_id"] = entry["env_id"]
    env = cfg.setdefault("env", {})
    env["hand"] = space["hand"]
    env["control"] = space.get("control", "actuators")
    env.update(copy.deepcopy(space.get("env") or {}))
    for k, v in (space.get("set") or {}).items():
        set_dotted(cfg, k, copy.deepcopy(v))
    cfg["seed"] = int(seed)
    return yaml.safe_load(yaml.safe_dump(cfg))  # plain types, as config.yaml stores it


def rollout_steps(cfg: dict) -> int:
    """Env steps PPO takes for `total_timesteps`: whole rollouts of n_steps x num_envs."""
    batch = int(cfg["ppo"].get("n_steps", 2048)) * int(cfg["num_envs"])
    return int(math.ceil(int(cfg["total_timesteps"]) / batch) * batch)


def plan(suite: dict, out: str, tasks=None, spaces=None) -> Plan:
    """Every run of the suite (restricted to `tasks`, train task names, and to `spaces`,
    action-space row names), skipping tasks that cannot run here (with the reason)."""
    names = [t["task"] for t in suite["tasks"]]
    if tasks:
        unknown = [t for t in tasks if t not in names]
        if unknown:
            raise ArgumentError(
                f"argument `tasks`: {', '.join(map(repr, unknown))} not in suite {suite['name']!r}; allowed: "
                f"{', '.join(names)}"
            )
    if spaces:
        rows = list(
            dict.fromkeys(
                space_name(s) for t in suite["tasks"] if not tasks or t["task"] in tasks for s in t["action_spaces"]
            )
        )
        unknown = [s for s in spaces if s not in rows]
        if unknown:
            raise ArgumentError(
                f"argument `spaces`: {', '.join(map(repr, unknown))} not in suite {suite['name']!r}; allowed: "
                f"{', '.join(rows)}"
            )
    p = Plan(suite=suite, out=out)
    order = []
    for ti, entry in enumerate(suite["tasks"]):
        if tasks and entry["task"] not in tasks:
            continue
        why = _unavailable(entry, suite["_path"])
        if why:
            p.skipped[entry["task"]] = why
            continue
        seeds = entry.get("seeds", suite["seeds"])
        for si, space in enumerate(entry["action_spaces"]):
            name = space_name(space)
            if spaces and name not in spaces:
                continue
            first = run_config(entry, space, seeds[0], suite["_path"])
            # A bad override (`set:`) fails here, before any run, naming the cell.
            check_train_config(first, f"suite {suite['name']!r}, task {entry['task']!r}, action space {name!r}")
            p.cells.append((entry, space, first))
            for k, seed in enumerate(seeds):
                cfg = run_config(entry, space, seed, suite["_path"])
                d = os.path.join(out, "runs", entry["task"], slug(name), f"s{seed}")
                order.append(
                    (
                        (k, ti, si),
                        Run(
                            entry["task"],
                            entry["name"],
                            name,
                            space.get("group", name),
                            int(seed),
                            cfg,
                            d,
                            rollout_steps(cfg),
                        ),
                    )
                )
    # Seed by seed: a suite stopped half-way has every cell's first seeds.
    p.runs = [r for _, r in sorted(order, key=lambda x: x[0])]
    return p


def finished(run_dir: str) -> bool:
    """A run is finished when its summary.json exists and parses (train writes it last)."""
    try:
        with open(os.path.join(run_dir, "summary.json")) as f:
            json.load(f)
        return os.path.isfile(os.path.join(run_dir, "eval.csv"))
    except (OSError, ValueError):
        return False


# ---------------------------------------------------------------------------------------
# Running


def _duration(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def _write_json(path, obj):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=2)
    os.replace(tmp, path)


def _same_config(run: Run) -> bool | None:
    """For a finished run: does its config.yaml equal the planned config?"""
    p = os.path.join(run.run_dir, "config.yaml")
    if not os.path.isfile(p):
        return None
    return read_yaml_file(p, "run config") == run.cfg


def _resumable(run: Run) -> bool:
    """An unfinished earlier attempt of this very run left a checkpoint to continue from."""
    from . import checkpoints

    path = os.path.join(run.run_dir, "config.yaml")
    if not checkpoints.exists(os.path.join(run.run_dir, "checkpoint")) or not os.path.isfile(path):
        return False
    return read_yaml_file(path, "run config") == run.cfg


def train_run(run: Run, suite_name: str = "", callback=None) -> dict:
    """Train one run into its folder: continue an unfinished earlier attempt of the same
    config from its checkpoint (`deltahands train --resume`), else start it afresh
    (removing whatever an earlier attempt left)."""
    from .train import train

    if _resumable(run):
        return train(run.cfg, run.run_dir, progress_bar=False, callback=callback, resume=True)
    if os.path.isdir(run.run_dir):
        shutil.rmtree(run.run_dir)
    os.makedirs(run.run_dir)
    meta = {
        "suite": suite_name,
        "task": run.task,
        "task_name": run.label,
        "action_space": run.space,
        "group": run.group,
        "hand": run.cfg["env"]["hand"],
        "control": run.cfg["env"]["control"],
        "action_dim": _action_dim(run.cfg),
        "seed": run.seed,
        "budget_timesteps": int(run.cfg["total_timesteps"]),
        "git": git_commit(),
        "versions": versions(),
        "machine": machine(),
        "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "argv": sys.argv,
    }
    _write_json(os.path.join(run.run_dir, "meta.json"), meta)
    return train(run.cfg, run.run_dir, progress_bar=False, callback=callback)


def _bar_callback(bar):
    from stable_baselines3.common.callbacks import BaseCallback

    class Bar(BaseCallback):
        def __init__(self):
            super().__init__()
            self.last = 0

        def _on_step(self):
            if self.num_timesteps > self.last:
                bar.update(self.num_timesteps - self.last)
                self.last = self.num_timesteps
            return True

    return Bar()


def _measured(path: str, ra: dict, cfg: dict) -> bool:
    """Is the random-action measure at `path` one of these parameters and action space?"""
    try:
        with open(path) as f:
            old = json.load(f)
    except (OSError, ValueError):
        return False
    if not old.get("available"):  # measured again: the env may provide the state by now
        return False
    same = old.get("hand") == cfg["env"]["hand"] and old.get("control") == cfg["env"]["control"]
    return same and all(old.get(k) == v for k, v in ra.items())


def run_suite(
    suite_path: str,
    out: str,
    tasks=None,
    progress: bool = True,
    random_actions: bool = True,
    log=print,
    spaces=None,
    allow_dirty: bool = False,
) -> dict:
    """Run every unfinished run of the suite into `out` (see the module docstring), only
    those of `tasks` and `spaces` (action-space row names) when given: two processes given
    disjoint `spaces` and separate `out` directories share a machine or split a suite. Returns
    `trained` and `skipped` (finished before) run keys, `failed` (key -> error), the
    `skipped_tasks` (task -> reason) and `random_actions` (cells measured)."""
    import torch

    torch.set_num_threads(1)
    suite = load_suite(suite_path)
    changed = uncommitted_sources(suite["_path"])
    if changed and not allow_dirty:
        raise ConfigError(
            f"suite {suite['name']!r} is a committed suite and these files it depends on have uncommitted changes: "
            f"{', '.join(changed[:10])}{' ...' if len(changed) > 10 else ''}; commit them (every published run names "
            "its commit), or pass --allow-dirty for an experiment (its runs are marked dirty in the report)"
        )
    p = plan(suite, out, tasks, spaces)
    _write_suite(suite, out)
    for task, why in p.skipped.items():
        log(f"deltahands benchmark: skipping task {task!r}: {why}")

    # Finished runs must be runs of this suite: a changed config is not silently reused.
    done = [r for r in p.runs if finished(r.run_dir)]
    for r in done:
        if _same_config(r) is False:
            raise ConfigError(
                f"{r.run_dir}: a finished run with another config than suite {suite['name']!r} plans; use "
                "another --out or delete that run"
            )
    todo = [r for r in p.runs if not finished(r.run_dir)]

    status = {
        "suite": suite["name"],
        "suite_file": suite["_path"],
        "tasks": tasks or [t["task"] for t in suite["tasks"]],
        "skipped_tasks": p.skipped,
        "runs_planned": len(p.runs),
        "runs_finished_before": len(done),
        "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "git": git_commit(),
    }
    _write_json(os.path.join(out, "status.json"), status)
    measured = _measure_random_actions(p, suite, out, log) if random_actions else []
    log(f"suite {suite['name']!r}: {len(p.runs)} runs, {len(done)} finished before, {len(todo)} to run into {out}")
    trained, failed = _train_runs(p, suite, done, todo, progress)
    status.update(
        finished=datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        trained=trained,
        failed=failed,
        complete=not failed and all(finished(r.run_dir) for r in p.runs),
    )
    _write_json(os.path.join(out, "status.json"), status)
    return {
        "trained": trained,
        "skipped": [r.key for r in done],
        "failed": failed,
        "skipped_tasks": p.skipped,
        "random_actions": measured,
        "runs": [r.key for r in p.runs],
    }


def _write_suite(suite: dict, out: str) -> None:
    """The results directory with its .gitignore and the suite as it was run."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, ".gitignore"), "w") as f:
        f.write(GITIGNORE)
    saved = {k: v for k, v in suite.items() if not k.startswith("_")}
    with open(os.path.join(out, "suite.yaml"), "w") as f:
        yaml.safe_dump(saved, f, sort_keys=False)


def _measure_random_actions(p, suite: dict, out: str, log) -> list[str]:
    """The training-free measure of every cell not measured yet with these settings."""
    measured = []
    for entry, space, cfg in p.cells:
        d = os.path.join(out, "random_actions", entry["task"])
        path = os.path.join(d, f"{slug(space_name(space))}.json")
        ra = dict(RANDOM_DEFAULTS, **(suite.get("random_actions") or {}), **(entry.get("random_actions") or {}))
        if _measured(path, ra, cfg):
            continue
        res = random_action_measure(cfg["env_id"], cfg.get("env", {}), **ra)
        res.update(
            task=entry["task"],
            task_name=entry["name"],
            action_space=space_name(space),
            group=space.get("group", space_name(space)),
            env_id=cfg["env_id"],
            hand=cfg["env"]["hand"],
            control=cfg["env"]["control"],
        )
        os.makedirs(d, exist_ok=True)
        _write_json(path, res)
        measured.append(f"{entry['task']}/{space_name(space)}")
        if res.get("available"):
            log(
                f"random actions, {entry['name']} {space_name(space)}: {res['useful']} of {res['samples']} "
                f"sequences reach: {res['state']}"
            )
        else:
            log(f"random actions, {entry['name']} {space_name(space)}: not available: {res['reason']}")
    return measured


def _train_runs(p, suite: dict, done: list, todo: list, progress: bool) -> tuple[list, dict]:
    """Train the unfinished runs in order under one progress bar; a failing run is written
    down (its error.txt) and the suite goes on."""
    from tqdm import tqdm

    bar = tqdm(
        total=sum(r.steps for r in p.runs),
        initial=sum(r.steps for r in done),
        unit="step",
        unit_scale=True,
        dynamic_ncols=True,
        disable=not progress,
        desc=f"{suite['name']}",
        mininterval=0.5 if sys.stderr.isatty() else 30.0,
    )
    trained, failed = [], {}
    try:
        for i, r in enumerate(todo):
            bar.set_postfix_str(f"run {len(done) + i + 1}/{len(p.runs)}: {r.label} {r.space} s{r.seed}")
            start = bar.n
            try:
                s = train_run(r, suite["name"], callback=_bar_callback(bar))
            except Exception as exc:  # one failing run does not stop an overnight suite
                with open(os.path.join(r.run_dir, "error.txt"), "w") as f:
                    f.write(traceback.format_exc())
                failed[r.key] = f"{type(exc).__name__}: {exc}"
                bar.write(f"run {r.key} failed ({failed[r.key]}); see {os.path.join(r.run_dir, 'error.txt')}")
                bar.update(start + r.steps - bar.n)
                continue
            bar.update(start + r.steps - bar.n)
            trained.append(r.key)
            bar.write(
                f"{r.label} {r.space} s{r.seed}: success {100 * s['success_rate']:.0f}% on {s['eval_episodes']} "
                f"held-out episodes, {_duration(s['wall_time_s'])}, {s['env_steps_per_s']:.0f} env steps/s"
            )
    finally:
        bar.close()
    return trained, failed
