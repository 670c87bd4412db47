"""The viewer's frame-rate benchmark: for each task, a policy plays in the viewer with a
headless Chromium connected, as fast as the loop goes (speed unlimited), and the control
steps per second it reaches are printed beside the 20 of real time.

    python -m deltahands.viewer.bench [--steps 200] [--run TASK=RUN_DIR ...] [--no-browser]

Without a run for a task, the policy is the task's committed headline model
(``training/results/<config>/headline``, in a checkout) or, where there is none (the cable),
an untrained PPO of the task's shipped config (its network size, so its inference costs
what a trained one's does), saved as a run directory in a temporary folder. One control
step is the policy, the env step, the scene update sent to the page and, at 10 Hz, the
panel.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def untrained_run(task: str, run_dir: str, env: dict | None = None) -> str:
    """A run directory (the pickle-free policy files, model.zip, vecnormalize.pkl,
    config.yaml) of an untrained PPO with the task's shipped config: for the benchmark and
    the tests."""
    import yaml
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from .. import tasks
    from ..configs import __path__ as configs_path
    from ..sb3 import make_vec_env

    entry = tasks.get(task)
    with open(os.path.join(list(configs_path)[0], entry.train_config)) as f:
        cfg = yaml.safe_load(f)
    cfg["env"].update(env or {})
    cfg["num_envs"] = 2
    os.makedirs(run_dir, exist_ok=True)
    venv = VecNormalize(make_vec_env(cfg["env_id"], num_envs=2, seed=0, **cfg["env"]))
    pk = dict(cfg["ppo"].get("policy_kwargs", {}))
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, policy_kwargs=pk, device="cpu", seed=0)
    model.save(os.path.join(run_dir, "model.zip"))
    venv.save(os.path.join(run_dir, "vecnormalize.pkl"))
    from ..training.policy_files import save_policy

    save_policy(run_dir, model, venv)
    with open(os.path.join(run_dir, "config.yaml"), "w") as f:
        yaml.safe_dump(cfg, f)
    venv.close()
    return run_dir


def headline_run(task: str) -> str | None:
    """The committed headline run of `task` in this checkout, if there is one."""
    from .. import tasks

    stem = os.path.splitext(tasks.get(task).train_config)[0]
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    d = os.path.join(root, "training", "results", stem, "headline")
    return d if os.path.isfile(os.path.join(d, "model.zip")) else None


def bench_task(task: str, run_dir: str, steps: int = 200, browser: bool = True, realtime_steps: int = 60) -> dict:
    """Control steps per second of the viewer playing `run_dir`'s policy on `task`."""
    from . import serve

    app = serve(run=run_dir, port=0, paused=True, verbose=False)
    b = None
    try:
        if browser:
            from .browser import Browser

            b = Browser()
            b.open(app.url)
        app.speed = 0.0  # unlimited: how fast the loop can go
        for _ in range(10):  # warm up (the first frames build the scene)
            app.session.step()
            app.draw()
        # The session alone (policy, env step, reward terms): what the view adds is the rest.
        t0 = time.perf_counter()
        for _ in range(steps):
            app.session.step()
        alone = steps / (time.perf_counter() - t0)
        app.session.reset(0)
        f0, t0 = app.frames, time.perf_counter()
        app.playing = True
        while app.frames - f0 < steps:
            time.sleep(0.01)
        dt = time.perf_counter() - t0
        app.playing = False
        n = app.frames - f0
        # Then at the default speed: does the loop hold 20 steps per second?
        app.speed = 1.0
        f1, t1 = app.frames, time.perf_counter()
        app.playing = True
        while app.frames - f1 < realtime_steps:
            time.sleep(0.005)
        app.playing = False
        realtime = (app.frames - f1) / (time.perf_counter() - t1)
        draws = sorted(app.draw_times[-n:])
        return {
            "task": task,
            "steps": n,
            "steps_per_s": n / dt,
            "session_steps_per_s": alone,
            "realtime_steps_per_s": realtime,
            "draw_ms_median": 1e3 * draws[len(draws) // 2],
            "browser": browser,
        }
    finally:
        if b is not None:
            b.close()
        app.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deltahands.viewer.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--tasks", nargs="+", default=["cube", "cap", "cloth", "cable"])
    p.add_argument("--run", action="append", default=[], metavar="TASK=RUN_DIR", help="a trained run for a task")
    p.add_argument("--no-browser", action="store_true", help="no page connected (the server's side alone)")
    a = p.parse_args(argv)
    runs = dict(r.split("=", 1) for r in a.run)
    with tempfile.TemporaryDirectory() as tmp:
        for task in a.tasks:
            run = runs.get(task) or headline_run(task)
            what = "trained" if run else "untrained"
            run = run or untrained_run(task, os.path.join(tmp, task))
            r = bench_task(task, run, a.steps, browser=not a.no_browser)
            print(f"{task}: policy of {run} ({what})")
            verdict = "keeps up" if r["steps_per_s"] >= 20 else "SLOWER than real time"
            print(
                f"{task}: {r['steps_per_s']:.0f} control steps/s ({verdict} with 20; "
                f"{r['session_steps_per_s']:.0f}/s without the view; {r['realtime_steps_per_s']:.1f}/s at speed 1), "
                f"scene update {r['draw_ms_median']:.1f} ms "
                f"median, {r['steps']} steps, {'a headless Chromium connected' if r['browser'] else 'no page'}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
