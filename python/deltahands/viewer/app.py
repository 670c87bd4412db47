"""The viewer's web app: a viser server whose page shows the env in 3D and carries the
panels (env choosers, run and playback, live reward terms and info, teleoperation sliders,
recording), and the loop thread that steps the env at the control rate.

Every page callback goes through `ViewerApp._guard`: an error is shown on the page (the
status line and a notification) and printed, and the server goes on. Nothing a page sends
can stop it.
"""

from __future__ import annotations

import math
import socket
import threading
import time
import traceback

import numpy as np

from .. import tasks
from .._native import HandSpec
from ..errors import ArgumentError, DeltaHandsError
from .scene import SceneDrawer
from .session import CONTROLS, DRIVERS, Session

#: The JavaScript that gives the wrist to the keyboard: viser has no key events, so the
#: page's own handlers write the keys held into the "wrist keys" text field, whose
#: updates the server receives like any input's. (An <img> whose load fails is the way
#: an HTML element that viser inserts can run code.)
_KEYS_JS = r"""
if (!window.__dhKeys) {
  window.__dhKeys = new Set();
  const keys = "adwsrfqe";
  const field = () => {
    for (const t of document.querySelectorAll("label, p, span, div")) {
      if (t.childElementCount === 0 && t.textContent.trim() === "wrist keys") {
        let e = t;
        while (e && !e.querySelector("input")) e = e.parentElement;
        if (e) return e.querySelector("input");
      }
    }
    return null;
  };
  const send = () => {
    const el = field();
    if (!el) return;
    const v = [...window.__dhKeys].sort().join("");
    Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set.call(el, v);
    el.dispatchEvent(new Event("input", { bubbles: true }));
  };
  const typing = (ev) => ev.target && (ev.target.tagName === "INPUT" || ev.target.tagName === "TEXTAREA");
  window.addEventListener("keydown", (ev) => {
    const k = ev.key.toLowerCase();
    if (typing(ev) || !keys.includes(k) || window.__dhKeys.has(k)) return;
    window.__dhKeys.add(k); send();
  });
  window.addEventListener("keyup", (ev) => {
    const k = ev.key.toLowerCase();
    if (!window.__dhKeys.delete(k)) return;
    send();
  });
  window.addEventListener("blur", () => { window.__dhKeys.clear(); send(); });
}
"""


class PortInUseError(ArgumentError):
    """The asked port is taken (viser would silently move to another one)."""


def _check_port(host: str, port: int) -> None:
    if port == 0:
        return
    s = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as asyncio's server binds
    try:
        s.bind((host, port))
    except OSError as e:
        raise PortInUseError(
            f"argument `--port`: port {port} on {host} is not free ({e.strerror}); pass another --port, or --port 0 "
            "for any free port"
        ) from None
    finally:
        s.close()


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}"
    return str(v)


def status_markdown(st: dict, fps: float | None = None) -> str:
    """The live panel: the step, return, reward terms, success and the task's info."""
    lines = [
        f"**{st['task']}** · {st['hand']} · {st['control']} ({st['action_mode']}) · driver **{st['driver']}**",
        "",
        f"seed {st['seed']} · step {st['steps']} · return {st['return']:.3f} · is_success **{_fmt(st['is_success'])}**",
    ]
    if fps is not None:
        lines[-1] += f" · {fps:.1f} steps/s"
    lines += ["", "| reward term | value |", "|---|---:|"]
    lines += [f"| {k} | {v:+.4f} |" for k, v in st["terms"].items()]
    lines += [f"| **total** | **{st['reward']:+.4f}** |", "", "| task metric | value |", "|---|---:|"]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in st.get("metrics", {}).items()]
    lines += ["", "| info | value |", "|---|---:|"]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in st["info"].items() if k != "is_success"]
    if st.get("last_episode"):
        e = st["last_episode"]
        lines += [
            "",
            f"last episode: seed {e['seed']}, {e['steps']} steps, return {e['return']:.2f}, success "
            f"{_fmt(e['is_success'])}",
        ]
    if st.get("recording"):
        r = st["recording"]
        lines += ["", f"**recording**: {r['episodes']} episodes done, this one seeded {r['next_seed']}"]
    return "\n".join(lines)


class ViewerApp:
    """A viser server showing `session`, on `host`:`port` (0 for any free port)."""

    def __init__(
        self,
        session: Session,
        host: str = "127.0.0.1",
        port: int = 8080,
        speed: float = 1.0,
        playing: bool = True,
        datasets: str = "datasets",
        verbose: bool = True,
    ):
        import viser

        _check_port(host, port)
        self.server = viser.ViserServer(host=host, port=port, label="DeltaHands", verbose=verbose)
        got = self.server.get_port()
        if port != 0 and got != port:
            # viser moves to the next free port silently; a URL the user did not ask for
            # would be a surprise (or another app's page), so say so and stop.
            self.server.stop()
            raise PortInUseError(
                f"argument `--port`: port {port} on {host} was taken while starting (viser moved to {got}); pass "
                "another --port, or --port 0 for any free port"
            )
        self.host, self.port = host, got
        self.session = session
        self.speed = float(speed)
        self.playing = bool(playing)
        self.datasets = datasets
        self.verbose = verbose
        self.fps = 0.0
        self.frames = 0
        self.draw_times: list[float] = []
        self._step_request = 0
        self._dirty = True
        self._stop = threading.Event()
        self._gui_lock = threading.RLock()
        self.last_error: str | None = None
        sc = self.server.scene
        sc.set_up_direction("+z")
        # The default environment map is fetched from the internet; lights need nothing.
        sc.configure_environment_map(None)
        sc.configure_default_lights(False)
        # The software renderer's light (from above, in front) plus ambient, so that faces
        # turned away stay readable.
        sc.add_light_ambient("/lights/ambient", intensity=1.2)
        sc.add_light_directional("/lights/key", intensity=2.0, position=(0.3, -0.5, 0.8), cast_shadow=False)
        sc.add_light_directional("/lights/fill", intensity=0.6, position=(-0.4, 0.6, 0.5), cast_shadow=False)
        self.drawer = SceneDrawer(sc)
        self._build_gui()
        self._set_camera()
        self.server.on_client_connect(lambda client: self._camera_for(client))
        self._thread = threading.Thread(target=self._loop, name="deltahands-view", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    # -- errors -------------------------------------------------------------------------

    def _error(self, msg: str) -> None:
        self.last_error = msg
        self.g_message.content = f"<div style='color:#c0392b;font-size:0.85em'>{msg}</div>"
        for c in self.server.get_clients().values():
            c.add_notification(title="deltahands view", body=msg, color="red", auto_close_seconds=8.0)
        if self.verbose:
            print(f"deltahands view: {msg}")

    def _ok(self, msg: str = "") -> None:
        self.last_error = None
        self.g_message.content = f"<div style='font-size:0.85em'>{msg}</div>"

    def _guard(self, fn):
        """A callback that reports its errors on the page instead of raising."""

        def wrapped(event=None):
            try:
                with self._gui_lock:
                    fn(event)
            except DeltaHandsError as e:
                self._error(str(e))
            except Exception as e:  # a bug: say so, keep serving
                self._error(f"{type(e).__name__}: {e}")
                if self.verbose:
                    traceback.print_exc()

        return wrapped

    # -- the page -----------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        s = self.session
        gui.configure_theme(control_width="large", dark_mode=False, show_share_button=False)
        self.g_message = gui.add_html("", order=0)
        with gui.add_folder("Env", order=1):
            self.g_task = gui.add_dropdown("task", tuple(tasks.names()), initial_value=s.task)
            self.g_hand = gui.add_text(
                "hand", s.hand_name, hint=f"a preset ({', '.join(HandSpec.presets())}) or the path of a hand TOML file"
            )
            self.g_control = gui.add_dropdown(
                "control", CONTROLS, initial_value=s.control if s.control in CONTROLS else CONTROLS[0]
            )
            self.g_apply = gui.add_button("Apply")
            self.g_seed = gui.add_number("seed", s.seed, step=1)
            self.g_reset = gui.add_button("Reset with seed")
        with gui.add_folder("Playback", order=2):
            self.g_run = gui.add_text(
                "run dir", s.run_dir or "", hint="a training run directory (model.zip, vecnormalize.pkl, config.yaml)"
            )
            self.g_load = gui.add_button("Load run")
            self.g_driver = gui.add_dropdown("driver", DRIVERS, initial_value=s.driver)
            self.g_play = gui.add_button("Pause" if self.playing else "Play")
            self.g_step = gui.add_button("Step")
            self.g_speed = gui.add_slider(
                "speed",
                min=0.05,
                max=1.0,
                step=0.05,
                initial_value=min(1.0, self.speed),
                hint="fraction of real time (1 = 20 control steps per second)",
            )
            self.g_show_hand = gui.add_checkbox("show hand", True)
        with gui.add_folder("Status", order=3):
            self.g_status = gui.add_markdown(status_markdown(s.status()))
        self.g_teleop_folder = None
        self._build_teleop()
        with gui.add_folder("Record", order=5):
            self.g_out = gui.add_text("datasets root", self.datasets)
            self.g_record = gui.add_button("Record")
            self.g_save = gui.add_button("Stop and save")
        self.g_apply.on_click(self._guard(self._on_apply))
        self.g_reset.on_click(self._guard(lambda e: self._reset(int(self.g_seed.value))))
        self.g_load.on_click(self._guard(self._on_load))
        self.g_driver.on_update(self._guard(self._on_driver))
        self.g_play.on_click(self._guard(self._on_play))
        self.g_step.on_click(self._guard(self._on_step))
        self.g_speed.on_update(self._guard(lambda e: setattr(self, "speed", float(self.g_speed.value))))
        self.g_show_hand.on_update(self._guard(lambda e: self.drawer.set_hand_visible(self.g_show_hand.value)))
        self.g_record.on_click(self._guard(self._on_record))
        self.g_save.on_click(self._guard(self._on_save))

    def _build_teleop(self) -> None:
        """The teleoperation sliders of the current env (rebuilt when the hand changes):
        actuators (mm), platform targets (hand frame, mm), every software synergy's latent,
        and the wrist keys."""
        gui = self.server.gui
        s = self.session
        if self.g_teleop_folder is not None:
            self.g_teleop_folder.remove()
        self.g_teleop_folder = gui.add_folder("Teleoperation", order=4)
        self.g_act, self.g_tip, self.g_lat = [], [], {}
        ws = s.hand.workspace(resolution=11)
        lo, hi = np.asarray(ws["finger_min"]) * 1e3, np.asarray(ws["finger_max"]) * 1e3
        with self.g_teleop_folder:
            self.g_source = gui.add_markdown(f"input: **{s.source}**")
            with gui.add_folder("Actuators (mm)"):
                for i, st in enumerate(s.mapper.stroke):
                    a0 = round(float(s.cmd_actuators[i] * 1e3), 2)
                    h = gui.add_slider(f"a{i}", min=0.0, max=float(st * 1e3), step=0.05, initial_value=a0)
                    h.on_update(
                        self._guard(lambda e, i=i, h=h: self._moved(e, lambda: s.set_actuator(i, h.value * 1e-3)))
                    )
                    self.g_act.append(h)
            with gui.add_folder("Fingertips (hand frame, mm)", expand_by_default=False):
                for k in range(s.hand.num_fingers):
                    row = []
                    for j, axis in enumerate("xyz"):
                        h = gui.add_slider(
                            f"f{k} {axis}",
                            min=float(math.floor(lo[k, j])),
                            max=float(math.ceil(hi[k, j])),
                            step=0.1,
                            initial_value=round(float(np.clip(s.cmd_tips[k, j] * 1e3, lo[k, j], hi[k, j])), 1),
                        )
                        h.on_update(
                            self._guard(
                                lambda e, k=k: self._moved(
                                    e, lambda: s.set_tip(k, [x.value * 1e-3 for x in self.g_tip[k]])
                                )
                            )
                        )
                        row.append(h)
                    self.g_tip.append(row)
            for name in ("square", "circle", "circle_xy"):
                label = {"square": "square (S_folding)", "circle": "circle (S_opening)"}.get(name, name)
                with gui.add_folder(f"Synergy {label}", expand_by_default=False):
                    from .. import teleop

                    syn = teleop._synergy(name, s.hand)
                    hs = []
                    for i, (dim, a, b, unit) in enumerate(syn.dims):
                        h = gui.add_slider(
                            dim,
                            min=-1.0,
                            max=1.0,
                            step=0.01,
                            initial_value=round(float(s.cmd_latents[name][i]), 2),
                            hint=f"-1 = {a:.4g} {unit}, +1 = {b:.4g} {unit}",
                        )
                        h.on_update(
                            self._guard(
                                lambda e, name=name, i=i, h=h: self._moved(e, lambda: s.set_latent(name, i, h.value))
                            )
                        )
                        hs.append(h)
                    self.g_lat[name] = hs
            wrist = s.mapper.wrist_dim
            hint = (
                "hold D/A (x), W/S (y), R/F (z), Q/E (yaw) with the pointer on the 3D view"
                if wrist
                else "this env has no wrist"
            )
            self.g_keys = gui.add_text("wrist keys", "", hint=hint)
            self.g_keys.on_update(self._guard(lambda e: setattr(s, "keys", self.g_keys.value)))
            gui.add_html(
                f"<div style='font-size:0.8em;color:#666'>{hint}</div><img src='x:' style='display:none' "
                f"onerror='{_KEYS_JS.replace(chr(39), chr(34))}'>"
            )

    def _moved(self, event, apply) -> None:
        """A teleoperation slider moved in the page (not by the server's own sync)."""
        if event.client is None:
            return
        if self.session.driver != "teleop":
            # Teleoperation takes over from the policy at the targets it left: the sliders
            # move there, all but the one the operator holds.
            value = event.target.value
            self.session._take_over()
            self.g_driver.value = "teleop"
            self._sync_teleop()
            event.target.value = value
        apply()

    def _sync_teleop(self) -> None:
        """Move the sliders to the session's command (after a reset or a new env)."""
        s = self.session
        if len(self.g_act) != len(s.cmd_actuators) or len(self.g_tip) != s.hand.num_fingers:
            self._build_teleop()
            return
        # Rounded to the sliders' steps (the session keeps the exact command).
        for h, v in zip(self.g_act, s.cmd_actuators, strict=False):
            h.value = round(float(np.clip(v * 1e3, h.min, h.max)), 2)
        for row, tip in zip(self.g_tip, s.cmd_tips, strict=False):
            for h, v in zip(row, tip, strict=False):
                h.value = round(float(np.clip(v * 1e3, h.min, h.max)), 1)
        for name, hs in self.g_lat.items():
            for h, v in zip(hs, s.cmd_latents[name], strict=False):
                h.value = round(float(v), 2)

    def _sync_choosers(self) -> None:
        s = self.session
        self.g_task.value = s.task
        self.g_hand.value = s.hand_name
        if s.control in CONTROLS:
            self.g_control.value = s.control
        self.g_driver.value = s.driver
        self.g_seed.value = s.seed

    def _set_camera(self) -> None:
        cam = dict(type(self.session.env.unwrapped)._camera)
        eye, target = np.asarray(cam.get("eye", (0.17, -0.22, 0.16))), np.asarray(cam.get("target", (0.0, 0.0, 0.05)))
        # Farther than the software renderer's square image: the page is wide and has a panel.
        # The software renderer's view direction at one distance and field of view for
        # every task: the page is wider than its square images.
        self.fov = math.radians(34.0)
        eye = target + 0.4 * (eye - target) / np.linalg.norm(eye - target)
        # Looking a little right of the scene, which then sits in the free part of the page
        # left of the panel.
        f = target - eye
        right = np.cross(f, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        shift = 0.2 * np.linalg.norm(f) * right
        self.camera = (tuple(eye + shift), tuple(target + shift))
        ic = self.server.initial_camera
        ic.position, ic.look_at, ic.up = self.camera[0], self.camera[1], (0.0, 0.0, 1.0)
        for c in self.server.get_clients().values():
            self._camera_for(c)

    def _camera_for(self, client) -> None:
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position, client.camera.look_at = self.camera
        client.camera.fov = self.fov

    # -- callbacks ----------------------------------------------------------------------

    def apply_choice(self, task: str, hand: str, control: str) -> None:
        """What the Apply button does (the page's choosers' values): a new env, or an
        error on the page and the old env kept."""
        self._guard(lambda e: self._configure(task, hand, control))()

    def _configure(self, task, hand, control) -> None:
        s = self.session
        if task == s.task:
            kw = {k: v for k, v in s.env_kwargs.items() if k not in ("hand", "control")}
        else:  # a new task: its shipped training config's action space (delta mode)
            from ._trainer import training_env

            kw = training_env(tasks.get(task).name)
        s.configure(task, hand.strip() if isinstance(hand, str) else hand, control, kw, seed=int(self.g_seed.value))
        self._after_new_env()
        self._ok(f"built {s.task} with {s.hand_name}, {s.control}")

    def _after_new_env(self) -> None:
        self.drawer.clear()
        self._build_teleop()
        self._sync_choosers()
        self._set_camera()
        self._dirty = True

    def _on_apply(self, event) -> None:
        self._configure(self.g_task.value, self.g_hand.value, self.g_control.value)

    def _reset(self, seed: int) -> None:
        self.session.reset(seed)
        self._sync_teleop()
        self._sync_choosers()
        self._dirty = True
        self._ok(f"reset with seed {self.session.seed}")

    def load_run(self, run_dir: str) -> None:
        """What the Load run button does; a dead directory is an error on the page."""
        self._guard(lambda e: self._load(run_dir))()

    def _load(self, run_dir: str) -> None:
        self.session.load_run(run_dir.strip())
        self.g_run.value = run_dir
        self._after_new_env()
        self._ok(f"playing the policy of {run_dir}")

    def _on_load(self, event) -> None:
        self._load(self.g_run.value)

    def _on_driver(self, event) -> None:
        if event is not None and event.client is None:
            return
        try:
            self.session.set_driver(self.g_driver.value)
        finally:
            self.g_driver.value = self.session.driver
        if self.session.driver == "teleop":
            self.session._command_from_targets()
            self._sync_teleop()

    def _on_play(self, event) -> None:
        self.playing = not self.playing
        self.g_play.label = "Pause" if self.playing else "Play"

    def _on_step(self, event) -> None:
        self.playing = False
        self.g_play.label = "Play"
        self._step_request += 1

    def _on_record(self, event) -> None:
        s = self.session
        if s.recorder is not None:
            raise ArgumentError("argument `record`: already recording (Stop and save ends it)")
        s.start_recording()
        self._sync_teleop()
        self._dirty = True
        self._ok(f"recording from seed {s.seed}: drive the hand; every episode is kept until Stop and save")

    def _on_save(self, event) -> None:
        r = self.session.save_recording(self.g_out.value or self.datasets)
        self._ok(f"saved {r['episodes']} episodes ({r['steps']} steps) to {r['path']}")

    # -- the loop -----------------------------------------------------------------------

    def draw(self) -> None:
        """Send the current state to the page."""
        t = time.perf_counter()
        state = self.session.render_state()
        with self.server.atomic():
            self.drawer.draw(state)
        self.draw_times.append(time.perf_counter() - t)
        if len(self.draw_times) > 200:
            del self.draw_times[:100]

    def _loop(self) -> None:
        period = float(self.session.config.get("control_dt", 0.05))
        next_t = time.perf_counter()
        last_panel = 0.0
        stamps: list[float] = []
        while not self._stop.is_set():
            step = self.playing or self._step_request > 0
            if not step:
                if self._dirty:
                    self._dirty = False
                    self._safe(self.draw)
                    self.g_status.content = status_markdown(self.session.status())
                    self.g_source.content = f"input: **{self.session.source}**"
                time.sleep(0.01)
                next_t = time.perf_counter()
                continue
            if self._step_request > 0:
                self._step_request -= 1
            try:
                st = self.session.step()
                self.draw()
            except Exception as e:  # noqa: BLE001 - shown on the page; the loop goes on paused
                self.playing = False
                self.g_play.label = "Play"
                self._error(f"step failed: {type(e).__name__}: {e}")
                continue
            self.frames += 1
            now = time.perf_counter()
            stamps.append(now)
            stamps = stamps[-40:]
            if len(stamps) > 1:
                self.fps = (len(stamps) - 1) / (stamps[-1] - stamps[0])
            if now - last_panel > 0.1:  # the panel at 10 Hz: text is costly to re-lay out
                last_panel = now
                self.g_status.content = status_markdown(st, self.fps if self.playing else None)
                self.g_source.content = f"input: **{self.session.source}**"
            if self.speed > 0:
                next_t += period / self.speed
                delay = next_t - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -period:  # fell behind: do not burst to catch up
                    next_t = time.perf_counter()

    def _safe(self, fn) -> None:
        try:
            fn()
        except Exception as e:  # noqa: BLE001
            self._error(f"{type(e).__name__}: {e}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.server.stop()
        self.session.close()
