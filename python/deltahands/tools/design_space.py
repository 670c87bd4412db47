"""Design-space property tests: random hand designs, built and stepped on every task.

    python -m deltahands.tools.design_space --specs 2000 --out design_space.jsonl
    python -m deltahands.tools.design_space --table design_space.jsonl

`random_spec(rng)` draws a hand design from the whole space the spec format allows, not
just the presets: 1 to 6 fingers at even, jittered or random angles, geometry across the
ranges of the paper's design sweep (and a little beyond), per-finger geometry overrides,
tip sizes and offsets, palm layouts, and actuator topologies: one actuator per leg for a
third of the hands, random shared actuators (hardware synergies, 3 to 3N actuators)
whose coupling matrix has full column rank for the rest. Some draws are invalid on purpose (fingers
whose bases overlap, legs that cannot close); those must be refused with a
`ConfigError` that names the field.

`check_spec(toml, task)` builds the task's env with that hand and steps it with random
actions through its resets. The property: every spec either steps `steps` env steps with no
physics error and finite observations, and its start state holds (with the actuators
still, `action_mode="delta"` and zero actions, the first `HOLD_STEPS` steps end no episode),
or it is refused at construction with a `ConfigError` (for example, every task needs at
least two fingers, and the cube's start grasp must hold the cube).
Anything else (another exception, a physics error, a non-finite observation, a start that
falls apart by itself: an env no one could train on) is a failure.

CI runs a few dozen specs with a fixed seed (`tests/test_design_space.py`); the long mode
above runs thousands and reports the refusal and error rates per task.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
import traceback

import numpy as np

#: Ranges of the generator, m. The paper's finger is D_b 20, D_e 6, D_l 45, stroke 20 mm;
#: its design sweep spans D_b 15 to 25 and D_l 35 to 55 mm.
BASE_RADIUS = (0.012, 0.028)
EE_RADIUS = (0.004, 0.009)
LINK_LENGTH = (0.030, 0.060)
STROKE = (0.012, 0.026)
TIP_RADIUS = (0.004, 0.008)


def _u(rng, lo_hi) -> float:
    return float(rng.uniform(*lo_hi))


def _geometry(rng) -> dict:
    return dict(
        base_radius=_u(rng, BASE_RADIUS),
        ee_radius=_u(rng, EE_RADIUS),
        link_length=_u(rng, LINK_LENGTH),
        stroke=_u(rng, STROKE),
    )


def _angles(rng, n: int) -> list[float]:
    kind = rng.choice(3, p=[0.5, 0.35, 0.15])
    start = float(rng.uniform(0, 2 * math.pi))
    even = [start + 2 * math.pi * k / n for k in range(n)]
    if kind == 0:  # evenly spaced, as every preset
        return even
    if kind == 1:  # jittered by up to a tenth of the spacing
        return [a + float(rng.uniform(-0.1, 0.1)) * 2 * math.pi / n for a in even]
    return sorted(float(a) for a in rng.uniform(0, 2 * math.pi, n))  # anywhere (may overlap)


def _topology(rng, n: int) -> tuple[int, list[list[int]]]:
    """A random actuator assignment: three distinct actuators per finger, every actuator
    used, the coupling (which leg each actuator drives) of full column rank."""
    for _ in range(200):
        m = int(rng.integers(3, 3 * n + 1))
        legs = [list(map(int, rng.choice(m, 3, replace=False))) for _ in range(n)]
        used = {a for f in legs for a in f}
        if len(used) != m:
            continue
        c = np.zeros((3 * n, m))
        for k, f in enumerate(legs):
            for i, a in enumerate(f):
                c[3 * k + i, a] = 1.0
        if np.linalg.matrix_rank(c) == m:
            return m, legs
    return 3 * n, [[3 * k, 3 * k + 1, 3 * k + 2] for k in range(n)]


def random_spec(rng: np.random.Generator, name: str = "random") -> str:
    """The TOML text of a random hand design (see the module docstring)."""
    n = int(rng.integers(1, 7))
    geom = _geometry(rng)
    # A third of the hands have one actuator per leg, as paper-12: heavily coupled random
    # topologies cannot place their tips independently, so they alone would leave most
    # geometries untested on the grasping tasks.
    m, legs = _topology(rng, n) if rng.random() < 2 / 3 else (3 * n, [[3 * k, 3 * k + 1, 3 * k + 2] for k in range(n)])
    own = [_geometry(rng) if rng.random() < 0.25 else None for _ in range(n)]
    # Neighbouring bases need the sum of their base radii between their centres; draw the
    # layout radius around the smallest that fits evenly spaced fingers, so that some
    # draws overlap (more so with jittered or random angles) and must be refused.
    db = max((g or geom)["base_radius"] for g in own)
    fit = db / math.sin(math.pi / n) if n > 1 else 0.0
    radius = 0.0 if n == 1 and rng.random() < 0.5 else float(rng.uniform(0.9 * fit, 1.5 * fit + 0.01))
    lines = [f'name = "{name}"', f"num_actuators = {m}", "", "[geometry]"]
    lines += [f"{k} = {v!r}" for k, v in geom.items()]
    lines += ["", "[tip]", f"radius = {_u(rng, TIP_RADIUS)!r}"]
    off = [float(rng.uniform(-0.002, 0.002)), float(rng.uniform(-0.006, 0.0)), float(rng.uniform(0.004, 0.018))]
    lines += [f"offset = {off!r}", "", "[layout]", f"radius = {radius!r}", "coupling_link_length = 0.02"]
    lines += ["", "[mount]", "position = [0.0, 0.0, 0.12]", f"rpy = [{math.pi!r}, 0.0, 0.0]"]
    for a, f, g in zip(_angles(rng, n), legs, own, strict=False):
        lines += ["", "[[fingers]]", f"angle = {a % (2 * math.pi)!r}", f"actuators = {f}"]
        if g is not None:
            lines += ["[fingers.geometry]"] + [f"{k} = {v!r}" for k, v in g.items()]
    return "\n".join(lines) + "\n"


#: Env steps of the hold probe: a start state that ends its episode within them, with the
#: actuators still, is degenerate.
HOLD_STEPS = 10


#: Extra arguments a task is also checked with: the cube's start grasp needs fingers that
#: reach around a 30 mm cube, which most large or heavily coupled hands cannot, so the cube
#: is also stepped from the table, which every hand with two fingers can start from.
EXTRA_CASES = {"cube": [{"start": "table"}]}


def cases(task_names) -> list[tuple[str, dict]]:
    """(task, arguments) pairs to check: each task with its defaults, then its extra cases."""
    return [(t, {}) for t in task_names] + [(t, kw) for t in task_names for kw in EXTRA_CASES.get(t, [])]


def label(task: str, kwargs: dict) -> str:
    return " ".join([task] + [f"{k}={v}" for k, v in kwargs.items()])


def check_spec(toml: str, task: str, steps: int = 1000, seed: int = 0, **kwargs) -> dict:
    """Build `task` with the hand `toml`, step it `steps` env steps with random actions,
    then probe its start state.

    Returns ``{"outcome": "ok" | "refused" | "physics_error" | "nonfinite" | "degenerate"
    | "failure", "detail": ...}``: "refused" is a `ConfigError` at construction (the
    detail is its message), "ok" is every step done without a physics error and a start
    that holds still."""
    import gymnasium as gym

    from .. import tasks
    from ..errors import ConfigError

    entry = tasks.get(task)
    try:
        hand = __import__("deltahands").HandSpec.from_toml(toml)
        env = gym.make(entry.id, hand=hand, **kwargs)
    except ConfigError as e:
        return {"outcome": "refused", "detail": str(e).splitlines()[0][:300]}
    except Exception as e:  # noqa: BLE001 -- anything else is the finding
        return {"outcome": "failure", "detail": f"construction: {type(e).__name__}: {e}"[:500]}
    try:
        rng = np.random.default_rng(seed)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        episodes = 0
        for i in range(steps):
            obs, _, term, trunc, info = env.step(env.action_space.sample())
            if info.get("physics_error", False):
                return {"outcome": "physics_error", "detail": f"step {i} of episode {episodes}"}
            if not np.all(np.isfinite(obs)):
                return {"outcome": "nonfinite", "detail": f"step {i}"}
            if term or trunc:
                episodes += 1
                obs, _ = env.reset(seed=int(rng.integers(2**31)))
        held = _holds(entry.id, hand, seed, kwargs)
        if held is not None:
            return {"outcome": "degenerate", "detail": held}
        return {"outcome": "ok", "detail": f"{episodes} episodes"}
    except Exception as e:  # noqa: BLE001
        return {"outcome": "failure", "detail": f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"[:800]}
    finally:
        env.close()


def _holds(env_id: str, hand, seed: int, kwargs: dict) -> str | None:
    """None if the start state, with zero delta actions (actuators still), lasts
    `HOLD_STEPS` steps; else what ended it."""
    import gymnasium as gym

    env = gym.make(env_id, hand=hand, action_mode="delta", **kwargs)
    try:
        env.reset(seed=seed)
        zero = np.zeros(env.action_space.shape, env.action_space.dtype)
        for i in range(HOLD_STEPS):
            _, _, term, trunc, info = env.step(zero)
            if term or trunc:
                return f"the start ended at step {i} with the actuators still (info: {_flags(info)})"
        return None
    finally:
        env.close()


def _flags(info: dict) -> str:
    return ", ".join(k for k, v in info.items() if isinstance(v, (bool, np.bool_)) and v) or "none"


def run(specs: int, seed: int = 0, task_names=None, steps: int = 1000, out: str | None = None, log=print) -> list[dict]:
    """Draw `specs` designs from `seed` and check each on every task; with `out`, append a
    JSON line per (spec, case) and resume from the lines already there. A case is a task,
    or a task with the arguments of `EXTRA_CASES` (its "task" field says which)."""
    from .. import tasks

    names = task_names or tasks.names()
    done: list[dict] = []
    if out and os.path.exists(out):
        with open(out) as f:
            done = [json.loads(line) for line in f if line.strip()]
    seen = {(d["spec"], d["task"]) for d in done}
    rng = np.random.default_rng(seed)
    results = list(done)
    for i in range(specs):
        toml = random_spec(rng, name=f"random-{seed}-{i}")
        for t, kw in cases(names):
            if (i, label(t, kw)) in seen:
                continue
            t0 = time.perf_counter()
            r = {
                "spec": i,
                "task": label(t, kw),
                **check_spec(toml, t, steps, seed=i, **kw),
                "seconds": round(time.perf_counter() - t0, 2),
            }
            if r["outcome"] not in ("ok", "refused"):
                r["toml"] = toml
            results.append(r)
            if out:
                with open(out, "a") as f:
                    f.write(json.dumps(r) + "\n")
            if r["outcome"] not in ("ok", "refused") and log:
                log(f"spec {i} on {t}: {r['outcome']}: {r['detail']}")
        if log and (i + 1) % 50 == 0:
            log(f"{i + 1} specs checked")
    return results


def table(results: list[dict]) -> str:
    """Per task: specs checked, refused (with the commonest reasons), stepped without error,
    and every other outcome."""
    rows = [
        "| task | specs | refused | stepped, no error | physics errors | other failures | commonest refusals |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in sorted({r["task"] for r in results}):
        rs = [r for r in results if r["task"] == t]
        count = lambda o: sum(r["outcome"] == o for r in rs)  # noqa: E731, B023 (used in this iteration)
        reasons: dict = {}
        for r in rs:
            if r["outcome"] == "refused":
                key = _reason(r["detail"])
                reasons[key] = reasons.get(key, 0) + 1
        top = "; ".join(f"{k} ({v})" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])[:3])
        other = len(rs) - count("ok") - count("refused") - count("physics_error")
        rows.append(
            f"| {t} | {len(rs)} | {count('refused')} | {count('ok')} | {count('physics_error')} | {other} | {top} |"
        )
    return "\n".join(rows)


def _reason(detail: str) -> str:
    """A refusal's first complaint with its numbers blanked, so that alike refusals count
    together: "fingers[N].angle: finger N's base is N mm from finger N's"."""
    text = detail.removeprefix("invalid configuration: ")
    text = re.split(r"[;(]", text)[0].strip()
    return re.sub(r"\d+(\.\d+)?", "N", text)[:70]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deltahands.tools.design_space", description=__doc__.split("\n\n")[0])
    p.add_argument("--specs", type=int, default=1000, help="random hand designs to draw (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--task", nargs="+", default=None, help="tasks to check (default: every registered task)")
    p.add_argument("--steps", type=int, default=1000, help="random-action env steps per spec and task")
    p.add_argument("--out", default=None, help="JSON lines file; a rerun resumes from it")
    p.add_argument("--table", metavar="JSONL", help="print the Markdown table of a results file and exit")
    a = p.parse_args(argv)
    if a.table:
        with open(a.table) as f:
            print(table([json.loads(line) for line in f if line.strip()]))
        return 0
    if a.specs < 1 or a.steps < 1:
        p.error("--specs and --steps must be >= 1")
    results = run(a.specs, a.seed, a.task, a.steps, a.out)
    print(table(results))
    return 0 if all(r["outcome"] in ("ok", "refused") for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
