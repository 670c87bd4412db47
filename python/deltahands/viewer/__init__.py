"""``deltahands view``: a live 3D view of any env or policy in the browser, teleoperation
through the paper's synergy mapping, and the recording of demonstrations (docs/viewer.md).

The page is viser's (its WebGL client ships in its wheel): the server needs no display or
GL. Modules: `session` (the env, its driver and command; no viser), `commands` (teleop
commands to actions), `scene` (the 3D scene from ``render_state``), `rewards` (a step's
reward terms), `recording` (Minari datasets), `app` (the server, the panels and the loop),
`browser` (headless Chromium for the tests, the screenshots and the benchmark), `bench`
(the frame-rate benchmark) and `_trainer` (the only import of trainer modules).

Examples:
    >>> from deltahands.viewer import Session
    >>> s = Session("cube", "paper-9", "actuators")
    >>> _ = s.set_actuator(0, 0.015)
    >>> _ = s.step()
    >>> round(float(s.actuator_targets()[0]), 4)
    0.015
"""

from __future__ import annotations

from .session import Session

__all__ = ["Session", "serve", "main", "add_arguments"]


def serve(
    task: str = "cube",
    hand: str = "paper-9",
    control: str = "actuators",
    run: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    speed: float = 1.0,
    paused: bool = False,
    seed: int = 0,
    datasets: str = "datasets",
    env_kwargs: dict | None = None,
    verbose: bool = True,
):
    """Start the viewer and return its `ViewerApp` (``app.url``, ``app.close()``). With
    `run`, the env is the run's and its policy plays."""
    try:
        import viser  # noqa: F401
    except ImportError as e:
        from ..errors import MissingExtraError

        raise MissingExtraError("deltahands view needs viser: pip install 'deltahands[view]'") from e
    from .app import ViewerApp, _check_port

    _check_port(host, port)  # before building anything: a taken port is the cheapest error
    if env_kwargs is None:  # the action space that `deltahands train` uses for the task
        from .. import tasks
        from ._trainer import training_env

        env_kwargs = training_env(tasks.get(task).name)
    session = Session(task, hand, control, env_kwargs, seed=seed)
    if run:
        session.load_run(run)
    return ViewerApp(session, host=host, port=port, speed=speed, playing=not paused, datasets=datasets, verbose=verbose)


def add_arguments(parser) -> None:
    """The ``deltahands view`` options (the command line's parser calls this)."""
    from .. import tasks

    vw = parser
    vw.add_argument("--task", default="cube", help=f"the task ({', '.join(tasks.names())}; default cube)")
    vw.add_argument("--hand", default="paper-9", help="preset name or TOML path (default paper-9)")
    vw.add_argument("--control", default="actuators", help="actuators, fingertips or synergy:<name>")
    vw.add_argument(
        "--action-mode",
        choices=["absolute", "delta"],
        help="default: the task's training config's (delta), the space recorded demos train in",
    )
    vw.add_argument(
        "--wrist", action="store_true", help="cube and cap: the wrist's action dimensions (cloth and cable have them)"
    )
    vw.add_argument("--run", metavar="RUN_DIR", help="play this run's policy (its env arguments replace the above)")
    vw.add_argument("--port", type=int, default=8080, help="port (default 8080; 0 for any free port)")
    vw.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, this machine only)")
    vw.add_argument("--speed", type=float, default=1.0, help="fraction of real time (default 1: 20 steps per second)")
    vw.add_argument("--paused", action="store_true", help="start paused")
    vw.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    vw.add_argument("--out", default="datasets", help="datasets root of the Record button (default datasets/)")
    vw.set_defaults(func=main)


def main(args) -> int:
    """The ``deltahands view`` command (its parsed arguments)."""
    import time

    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"deltahands view: serving on {args.host}: anyone who can reach this address can watch and drive the "
            "env, load run directories and write datasets on this machine (docs/viewer.md)"
        )
    env = None
    if args.action_mode is not None or args.wrist:
        from .. import tasks
        from ._trainer import training_env

        env = training_env(tasks.get(args.task).name)
        if args.action_mode is not None:
            env["action_mode"] = args.action_mode
        if args.wrist:
            env["wrist"] = True
    app = serve(
        args.task,
        args.hand,
        args.control,
        run=args.run,
        host=args.host,
        port=args.port,
        speed=args.speed,
        paused=args.paused,
        seed=args.seed,
        datasets=args.out,
        env_kwargs=env,
        verbose=True,
    )
    print(
        f"deltahands view: {app.url} ({app.session.task}, {app.session.hand_name}, {app.session.control}); Ctrl+C stops"
    )
    import signal

    # A service manager's SIGTERM stops it as Ctrl+C does: the server closes its port.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        app.close()
    print("deltahands view: stopped")
    return 0
