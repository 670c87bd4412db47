"""The Optuna study of ``deltahands design``: storage, the objective, worker processes.

The storage is Optuna's: by default its journal file ``DIR/study.journal`` (append-only,
safe for several processes on one machine); any URL Optuna's RDB storage takes
(``sqlite:///...``, ``postgresql://...``, ``mysql+pymysql://...``) runs the same study
from several machines, each running the same command (Optuna's own distributed mode).
A study records its space, samples and seed, and a rerun with other settings is refused,
so a rerun resumes the same search: finished trials are kept and ``--trials`` counts them.

Trials record their worker's host and pid: a trial left running by a killed worker of this
host is marked failed when the study is opened again (RDB storages also get Optuna's
heartbeat, which catches workers of other machines).
"""

from __future__ import annotations

import multiprocessing
import os
import re
import socket
import sys
import time
import zlib

import numpy as np

from .._native import HandSpec
from ..errors import ConfigError, DeltaHandsError, MissingExtraError
from . import objectives as obj
from .names import design_name, redact  # noqa: F401 (redact: recheck's too)
from .space import Space

REFERENCE_HANDS = ("paper-12", "paper-9", "paper-5")
DEFAULT_STUDY = "deltahands-design"
#: Settings a study is created with; a rerun must match them.
SETTINGS = ("space", "samples", "seed", "objectives")


def _optuna():
    try:
        import optuna
    except ImportError:
        raise MissingExtraError("deltahands design needs Optuna: pip install 'deltahands[design]'") from None
    return optuna


def storage_url(storage: str | None, out: str) -> str:
    """The storage a study lives in: a URL, a journal file path, or by default DIR/study.journal."""
    return storage if storage else os.path.join(out, "study.journal")


def open_storage(url: str):
    optuna = _optuna()
    if "://" in url:
        # Heartbeats let any worker mark the trials of a dead worker (another machine's too)
        # as failed; 60 s is far above a trial's length.
        try:
            return _rdb_storage(url)
        except ImportError as e:  # SQLAlchemy's driver for the URL's dialect is missing
            raise MissingExtraError(
                f"--storage {redact(url)}: {e}; install the database driver, e.g. psycopg2-binary "
                "with postgresql+psycopg2://... or psycopg[binary] with postgresql+psycopg://..."
            ) from None
        except Exception as e:  # noqa: BLE001 -- a server that refuses, a bad URL: name the option
            raise ConfigError(f"--storage {redact(url)}: cannot open the storage: {str(e).splitlines()[0]}") from None
    from optuna.storages.journal import JournalFileBackend

    os.makedirs(os.path.dirname(os.path.abspath(url)), exist_ok=True)
    return optuna.storages.JournalStorage(JournalFileBackend(url))


def _rdb_storage(url: str, attempts: int = 5):
    """Optuna's RDB storage; commands started together on a fresh database race to create
    its tables (one gets a unique-constraint error), so the loser retries."""
    import warnings

    import optuna

    for i in range(attempts):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeat_interval
                return optuna.storages.RDBStorage(url, heartbeat_interval=60, grace_period=180)
        except ImportError:
            raise
        except Exception:
            if i == attempts - 1:
                raise
            time.sleep(1.0 + i)


def make_sampler(space: Space, seed: int, worker: int, start: int, shared: bool = False):
    """The space's sampler, seeded by the study seed, the worker and the trials already
    finished: a fresh sequential study is reproducible, and neither a second worker nor a
    resumed run replays the first run's draws. A ``shared`` study (a database URL, or
    trials running elsewhere) also mixes in this host and pid: commands on two machines
    are both worker 0 and would otherwise draw the same designs."""
    optuna = _optuna()
    s = space.sampler
    salt = [zlib.crc32(socket.gethostname().encode()), os.getpid()] if shared else []
    seq = int(np.random.SeedSequence([seed, worker, start, *salt]).generate_state(1)[0])
    if s["name"] == "tpe":
        return optuna.samplers.TPESampler(seed=seq, n_startup_trials=s.get("n_startup_trials") or 10, multivariate=True)
    return optuna.samplers.NSGAIISampler(seed=seq, population_size=s.get("population_size") or 50)


def settings(space: Space, samples: int, seed: int) -> dict:
    return {"space": space.to_yaml(), "samples": int(samples), "seed": int(seed), "objectives": list(space.objectives)}


def open_study(space: Space, url: str, name: str, samples: int, seed: int, create: bool = True):
    """Load or create the study; a loaded one must have been made with the same settings."""
    optuna = _optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(url)
    directions = [obj.OBJECTIVES[n].direction for n in space.objectives]
    want = settings(space, samples, seed)
    if create:
        study = optuna.create_study(storage=storage, study_name=name, directions=directions, load_if_exists=True)
    else:
        study = optuna.load_study(storage=storage, study_name=name)
    have = study.user_attrs.get("settings")
    if have is None and create:
        study.set_user_attr("settings", want)
    elif have is not None and create:
        for key, flag in (
            ("samples", "--samples"),
            ("seed", "--seed"),
            ("objectives", "space.objectives"),
            ("space", "the space"),
        ):
            if have[key] != want[key]:
                raise ConfigError(
                    f"{flag}: study `{name}` in {redact(url)} was made with {key} {_short(have[key])}, "
                    f"not {_short(want[key])}; "
                    "a study keeps its settings (use another --out, --study or --storage)"
                )
    return study


def _short(v) -> str:
    text = repr(v)
    return text if len(text) < 80 else text[:77] + "..."


def fail_dead_trials(study) -> int:
    """Mark failed the running trials whose worker (this host, by pid) is gone."""
    optuna = _optuna()
    host = socket.gethostname()
    n = 0
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        w = t.user_attrs.get("worker") or {}
        if w.get("host") == host and not _alive(w.get("pid")):
            study._storage.set_trial_user_attr(
                t._trial_id, "fail_reason", f"interrupted: worker {w.get('pid')} on {host} died"
            )
            study._storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)
            n += 1
    return n


def _alive(pid) -> bool:
    if not isinstance(pid, int):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def reason(stage: str, exc: Exception) -> str:
    """A refusal's first complaint with its numbers blanked, so that alike refusals count
    together: ``spec: fingers[N].angle: finger N's base is N mm from finger N's``."""
    text = str(exc).splitlines()[0].removeprefix("invalid configuration: ")
    text = re.split(r"; | \(", text)[0].strip()
    return f"{stage}: " + re.sub(r"\d+(\.\d+)?", "N", text)[:100]


class Objective:
    """The function Optuna calls: draw, validate, evaluate; invalid designs are pruned."""

    def __init__(self, space: Space, samples: int, seed: int, log=None):
        self.space, self.samples, self.seed, self.log = space, samples, seed, log

    def __call__(self, trial):
        optuna = _optuna()
        t0 = time.perf_counter()
        params = self.space.suggest(trial)  # every parameter first: a fixed-dimension trial
        name = design_name(trial.number)
        try:
            text = HandSpec.from_toml(self.space.toml(params, name)).to_toml()
            hand = HandSpec.from_toml(text)  # the design file's text is what is evaluated
        except ConfigError as e:
            why = reason("spec", e)
            trial.set_user_attr("pruned_reason", why)
            self._log(f"trial {trial.number}: pruned, {why}")
            raise optuna.TrialPruned(why) from None
        same = _evaluated_before(trial, text)
        if same is not None:  # NSGA-II bred a design already evaluated: its values are exact
            for key in ("toml", "fingers", "grasp"):
                trial.set_user_attr(key, text if key == "toml" else same.user_attrs.get(key))
            trial.set_user_attr("repeat_of", same.number)
            trial.set_user_attr("seconds", {"trial": time.perf_counter() - t0})
            self._log(f"trial {trial.number}: {name} repeats trial {same.number}")
            return list(same.values)
        try:
            values, details = obj.evaluate(hand, self.space.objectives, self.samples, self.seed)
        except DeltaHandsError as e:  # e.g. the force rig's physics refusing a geometry
            why = reason("objectives", e)
            trial.set_user_attr("pruned_reason", why)
            self._log(f"trial {trial.number}: pruned, {why}")
            raise optuna.TrialPruned(why) from None
        trial.set_user_attr("toml", text)
        trial.set_user_attr("fingers", hand.num_fingers)
        trial.set_user_attr("grasp", details.get("grasp"))
        trial.set_user_attr("seconds", {**details["seconds"], "trial": time.perf_counter() - t0})
        self._log(
            f"trial {trial.number}: {name}, {hand.num_fingers} fingers, {params['coupling']}: "
            + describe(values)
            + f" ({time.perf_counter() - t0:.1f} s)"
        )
        return [values[n] for n in self.space.objectives]

    def _log(self, line):
        if self.log:
            self.log(line)


def _evaluated_before(trial, text: str):
    """A finished trial of the same design (the spec but its name line), or None."""
    optuna = _optuna()
    key = text.split("\n", 1)[1]
    for t in trial.study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
        if t.user_attrs.get("toml", "").split("\n", 1)[-1] == key:
            return t
    return None


def describe(values: dict) -> str:
    return ", ".join(f"{n} {v:.4g}" for n, v in values.items())


def references(study, space: Space, samples: int, seed: int, log=None) -> dict:
    """The paper's hands on the same objectives, samples and seed (stored with the study)."""
    have = study.user_attrs.get("references")
    if have:
        return have
    out = {}
    for name in REFERENCE_HANDS:
        values, details = obj.evaluate(HandSpec.preset(name), space.objectives, samples, seed)
        out[name] = {"objectives": values, "grasp": details.get("grasp")}
        if log:
            log(f"reference {name}: {describe(values)}")
    study.set_user_attr("references", out)
    return out


def finished(study) -> int:
    optuna = _optuna()
    return len(
        study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED))
    )


def _optimize(
    space_yaml: str, url: str, name: str, trials: int, samples: int, seed: int, worker: int, log_to_stderr: bool
):
    """One worker: run trials until the study has ``trials`` finished ones."""
    from .space import load_space

    optuna = _optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = load_space(space_yaml)
    study = open_study(space, url, name, samples, seed, create=False)
    start = finished(study)
    running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    study.sampler = _recording(make_sampler(space, seed, worker, start, shared="://" in url or bool(running)))
    log = (lambda s: print(f"[worker {worker}] {s}", file=sys.stderr, flush=True)) if log_to_stderr else None
    done = optuna.study.MaxTrialsCallback(
        trials, states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    )
    if trials > start:
        study.optimize(Objective(space, samples, seed, log), n_trials=trials - start, callbacks=[done], catch=())


def _recording(sampler):
    """The sampler, made to record this worker on each trial as the trial is created (before
    the sampler's own work), so that a worker killed at any point leaves a trial that says
    whose it was."""
    inner = sampler.before_trial
    me = {"host": socket.gethostname(), "pid": os.getpid()}

    def before_trial(study, trial):
        study._storage.set_trial_user_attr(trial._trial_id, "worker", me)
        inner(study, trial)

    sampler.before_trial = before_trial
    return sampler


def _worker_entry(kwargs):  # a module-level function: spawned processes import it
    try:
        _optimize(**kwargs)
    except KeyboardInterrupt:
        pass


def run(
    space: Space,
    out: str,
    trials: int,
    samples: int,
    seed: int,
    storage: str | None = None,
    study_name: str | None = None,
    workers: int = 1,
    log=print,
) -> dict:
    """Run (or resume) the study to ``trials`` finished trials and write its outputs."""
    from . import report

    if workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {workers}")
    if samples < 1 or trials < 0:
        raise ConfigError("--samples must be >= 1 and --trials >= 0")
    os.makedirs(out, exist_ok=True)
    url = storage_url(storage, out)
    name = study_name or DEFAULT_STUDY
    study = open_study(space, url, name, samples, seed)
    stale = fail_dead_trials(study)
    if stale and log:
        log(f"marked {stale} trial(s) of dead workers as failed")
    start = finished(study)
    if log:
        log(
            f"study {name} in {redact(url)}: {start} finished trials, running to {trials} "
            f"({samples} grasps per object, seed {seed}, {workers} worker(s))"
        )
    references(study, space, samples, seed, log)
    t0 = time.perf_counter()
    kwargs = dict(
        space_yaml=space.to_yaml(),
        url=url,
        name=name,
        trials=trials,
        samples=samples,
        seed=seed,
        log_to_stderr=log is not None,
    )
    if workers == 1:
        _optimize(worker=0, **kwargs)
    else:
        _run_workers(workers, kwargs)
    wall = time.perf_counter() - t0
    study = open_study(space, url, name, samples, seed, create=False)
    result = report.write(study, out, url)
    result["wall_time_s"] = wall
    result["new_trials"] = finished(study) - start
    return result


def _run_workers(workers: int, kwargs: dict):
    """W processes on this machine against one storage; each gets an equal share of the
    cores for the grasp sampler's threads (the results do not depend on the thread count)."""
    ctx = multiprocessing.get_context("spawn")
    threads = os.environ.get("RAYON_NUM_THREADS") or str(max(1, (os.cpu_count() or 1) // workers))
    procs = []
    old = os.environ.get("RAYON_NUM_THREADS")
    os.environ["RAYON_NUM_THREADS"] = threads  # inherited by the spawned interpreters
    try:
        for w in range(workers):
            p = ctx.Process(target=_worker_entry, args=(dict(kwargs, worker=w),), name=f"design-worker-{w}")
            p.start()
            procs.append(p)
    finally:
        if old is None:
            os.environ.pop("RAYON_NUM_THREADS", None)
        else:
            os.environ["RAYON_NUM_THREADS"] = old
    try:
        for p in procs:
            p.join()
    except KeyboardInterrupt:
        for p in procs:
            p.terminate()
        raise
    bad = [p.exitcode for p in procs if p.exitcode != 0]
    if bad:
        raise DeltaHandsError(f"design workers exited with codes {bad}")
