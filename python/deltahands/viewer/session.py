"""One env as the viewer runs it: built from the page's choosers or a run directory, driven
by a trained policy, the task's scripted policy or teleoperation, stepped one control step
at a time, with the reward's terms, the info and the recording of teleoperated episodes.

Nothing here knows of viser: the app (`deltahands.viewer.app`) calls these methods from the
page's callbacks and its loop, and the tests call them directly. Every method takes the
session's lock, so the page's callbacks and the loop thread can interleave. A method given
bad input (an unknown task or hand, a dead run directory) raises the project's errors and
leaves the session as it was.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from .. import policies, tasks, teleop
from .._native import HandSpec
from ..errors import ArgumentError
from ..hands import resolve_hand
from . import rewards
from .commands import ActionMapper, wrist_action

#: What can drive the hand.
DRIVERS = ("teleop", "scripted", "policy")
#: The teleoperation inputs (besides a tracker): the page's slider groups.
CONTROLS = ("actuators", "fingertips", "synergy:square", "synergy:circle", "synergy:circle_xy")


def _hand_name(hand) -> str:
    return hand if isinstance(hand, str) else hand.name


class Session:
    """An env, its driver and its teleoperation command."""

    def __init__(
        self,
        task: str = "cube",
        hand: str = "paper-9",
        control: str = "actuators",
        env_kwargs: dict | None = None,
        seed: int = 0,
    ):
        self.lock = threading.RLock()
        self.env = None
        self.policy: Callable | None = None
        self.run_dir: str | None = None
        self.driver = "teleop"
        self.keys = ""
        self.tracker: Callable | None = None
        self.tracker_synergy = None
        self.tracker_frame = None
        self.tracker_reference = None
        self.recorder = None
        self.last_episode: dict | None = None
        self._listeners: list[Callable] = []
        self.configure(task, hand, control, env_kwargs, seed=seed)

    # -- building ---------------------------------------------------------------------

    def configure(
        self, task: str, hand: str, control: str, env_kwargs: dict | None = None, seed: int | None = None
    ) -> None:
        """Build the env of `task` with `hand` and `control` (and any other env arguments);
        raises UnknownNameError / ConfigError / ArgumentError naming the argument, leaving
        the running env untouched. Drops a loaded policy (its action space was another's)."""
        entry = tasks.get(task)
        if not isinstance(hand, str) or not hand.strip():
            raise ArgumentError(
                f"argument `hand`: expected a preset name ({', '.join(HandSpec.presets())}) or a TOML path, got "
                f"{hand!r}"
            )
        if hand.endswith(".toml") and not os.path.isfile(hand):
            raise ArgumentError(f"argument `hand`: no hand file {hand!r} (a preset name or the path of a TOML file)")
        spec = resolve_hand(hand)
        kw = {k: v for k, v in (env_kwargs or {}).items() if k not in ("hand", "control", "num_threads", "render_mode")}
        kw.update(hand=hand, control=control)
        if control.startswith("synergy:"):
            teleop._synergy(control, spec)  # an unknown synergy names the allowed ones
        make_kw = dict(kw)
        if kw.get("max_episode_steps") is None:
            make_kw.pop("max_episode_steps", None)
            make_kw["max_episode_steps"] = entry.level_time_limit(kw)
        env = gym.make(entry.id, **make_kw)
        try:
            mapper = ActionMapper(env)
        except Exception:
            env.close()
            raise
        with self.lock:
            if self.recorder is not None:
                self.stop_recording()
            old = self.env
            self.entry, self.task, self.hand_name, self.control = entry, entry.name, _hand_name(hand), control
            self.env_kwargs = kw
            self.env, self.mapper = env, mapper
            self.hand = env.unwrapped.hand
            self.config = env.unwrapped.config
            self.policy, self.run_dir = None, None
            if self.driver == "policy":
                self.driver = "teleop"
            self._scripted = None
            if old is not None:
                old.close()
            self.reset(getattr(self, "seed", 0) if seed is None else seed)

    def load_run(self, run_dir: str) -> None:
        """Play the policy of a finished training run (its env arguments become the env's).
        A directory that is not a finished run raises ArgumentError naming it."""
        if not isinstance(run_dir, str) or not os.path.isdir(run_dir):
            raise ArgumentError(
                f"argument `run`: {run_dir!r} is not a directory (a training run: model.zip, vecnormalize.pkl, "
                "config.yaml)"
            )
        if not os.path.isfile(os.path.join(run_dir, "config.yaml")):
            raise ArgumentError(f"argument `run`: {run_dir!r} holds no config.yaml (not a training run directory)")
        from ._trainer import load_actor

        try:
            cfg, act = load_actor(run_dir)
        except ArgumentError:
            raise
        except Exception as e:  # a broken model.zip or statistics file: say which run
            raise ArgumentError(
                f"argument `run`: cannot load the policy of {run_dir!r}: {type(e).__name__}: {e}"
            ) from e
        env = dict(cfg.get("env", {}))
        self.configure(tasks.get(cfg["env_id"]).name, env.pop("hand", "paper-9"), env.pop("control", "actuators"), env)
        with self.lock:
            self.policy, self.run_dir = act, run_dir
            self.driver = "policy"

    def set_driver(self, driver: str) -> None:
        if driver not in DRIVERS:
            raise ArgumentError(f"argument `driver`: expected one of {', '.join(DRIVERS)}, got {driver!r}")
        with self.lock:
            if driver == "policy" and self.policy is None:
                raise ArgumentError(
                    "argument `driver`: no policy loaded (give a run directory: --run RUN_DIR or the page's run field)"
                )
            if driver == "scripted" and self._scripted is None:
                try:
                    self._scripted = policies.scripted(self.entry.name)(self.env, commands="actuators")
                except Exception as e:
                    raise ArgumentError(
                        f"argument `driver`: the {self.task} scripted policy cannot drive this env: {e}"
                    ) from e
                self._scripted.reset()
            self.driver = driver

    def close(self) -> None:
        with self.lock:
            if self.env is not None:
                self.env.close()
                self.env = None

    # -- teleoperation command ---------------------------------------------------------

    def _command_from_targets(self) -> None:
        a = self.mapper.actuators(self.mapper.target)
        self.cmd_actuators = a
        self.cmd_tips = np.asarray(self.hand.fk(a), float)
        self.cmd_latents = {
            name.split(":")[1]: teleop.fit_latent(a, name, self.hand)
            for name in CONTROLS
            if name.startswith("synergy:")
        }
        self.source = "actuators"

    def _take_over(self) -> bool:
        """A slider moved while a policy drives: teleoperation takes over from the targets
        the driver has (so nothing jumps). Returns whether it did."""
        if self.driver == "teleop":
            return False
        self._command_from_targets()
        self.driver = "teleop"
        return True

    def set_actuator(self, i: int, value_m: float) -> bool:
        """Actuator `i`'s target (m, clipped to its stroke); the actuators become the
        teleoperation input. These setters return whether teleoperation took over from a
        policy."""
        with self.lock:
            took = self._take_over()
            if not 0 <= i < len(self.cmd_actuators):
                raise ArgumentError(f"argument `actuator`: expected 0 to {len(self.cmd_actuators) - 1}, got {i}")
            self.cmd_actuators[i] = float(np.clip(value_m, 0.0, self.mapper.stroke[i]))
            self.source = "actuators"
            return took

    def set_tip(self, k: int, xyz) -> bool:
        """Finger `k`'s platform target (hand frame, m); the fingertips become the input."""
        with self.lock:
            took = self._take_over()
            self.cmd_tips[k] = np.asarray(xyz, float)
            self.source = "fingertips"
            return took

    def set_latent(self, synergy: str, i: int, value: float) -> bool:
        """Latent dimension `i` of a software synergy ([-1, 1]); that synergy becomes the input."""
        with self.lock:
            took = self._take_over()
            z = self.cmd_latents[synergy]
            z[i] = float(np.clip(value, -1, 1))
            self.source = f"synergy:{synergy}"
            return took

    def set_tracker(self, tracker: Callable | None, synergy=None, frame=None, reference=None) -> None:
        """A tracker: `tracker()` returns operator fingertips X (3k) or None (no hand seen),
        retargeted through `deltahands.teleop.retarget(X, synergy, hand, frame=frame,
        reference=reference)` at every control step."""
        with self.lock:
            self.tracker, self.tracker_synergy, self.tracker_frame, self.tracker_reference = (
                tracker,
                synergy,
                frame,
                reference,
            )
            if tracker is not None:
                self.source = "tracker"

    def target(self) -> np.ndarray:
        """The teleoperation command as a normalised target in the env's control space."""
        m = self.mapper
        if self.source == "fingertips":
            return m.from_tips(self.cmd_tips)
        if self.source.startswith("synergy:"):
            name = self.source.split(":")[1]
            return m.from_latent(name, self.cmd_latents[name])
        if self.source == "tracker" and self.tracker is not None:
            X = self.tracker()
            if X is None:
                return m.target
            syn = self.tracker_synergy
            if isinstance(syn, str) and m.control == f"synergy:{syn.removeprefix('synergy:')}":
                return teleop.latent(X, syn, self.hand, frame=self.tracker_frame, reference=self.tracker_reference)
            return m.from_actuators(
                teleop.retarget(X, syn, self.hand, frame=self.tracker_frame, reference=self.tracker_reference)
            )
        return m.from_actuators(self.cmd_actuators)

    # -- stepping -----------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        """A new episode (seeded `seed`, else the next seed); while recording, the
        recording's next seed."""
        with self.lock:
            if self.recorder is not None:
                self.recorder.end(cut=True)
                seed = self.recorder.next_seed
            self.seed = int(self.seed + 1 if seed is None else seed)
            self.obs, self.info = self.env.reset(seed=self.seed)
            self.mapper.reset(self.obs)
            self._command_from_targets()
            if self._scripted is not None:
                self._scripted.reset()
            self.steps, self.ret, self.reward, self.terms, self.action = 0, 0.0, 0.0, {}, None
            self.last_info = None
            if self.recorder is not None:
                self.recorder.begin(self.seed, self.obs)

    def _action(self) -> np.ndarray:
        m = self.mapper
        if self.driver == "policy":
            a = np.asarray(self.policy(self.obs[None])[0], np.float32)
            m.observe(self.obs, a)
            return a
        if self.driver == "scripted":
            c = np.asarray(self._scripted(self.obs), float)
            n = self.hand.num_actuators
            return m.action(m.from_actuators(0.5 * (c[:n] + 1.0) * m.stroke), c[n:])
        return m.action(self.target(), wrist_action(self.keys, m.wrist_dim))

    def step(self) -> dict:
        """One control step of the current driver; returns `status()`. An episode that
        ends starts the next (the next seed, or the recording's)."""
        with self.lock:
            a = self._action()
            before = rewards.before_step(self.task, self.env.unwrapped._batch.task_state(0), self.last_info)
            obs, r, term, trunc, info = self.env.step(a)
            self.terms = rewards.terms(self.task, self.config, before, info, a, r)
            if self.recorder is not None:
                self.recorder.step(a, obs, r, term, trunc, info)
            self.obs, self.info, self.reward, self.action = obs, info, float(r), a
            self.last_info = info
            self.steps += 1
            self.ret += float(r)
            status = self.status()
            if term or trunc:
                self.last_episode = {
                    "seed": self.seed,
                    "steps": self.steps,
                    "return": self.ret,
                    "is_success": bool(info.get("is_success")),
                    "terminated": bool(term),
                }
                if self.recorder is not None:
                    self.recorder.end()
                self.reset()
            return status

    def render_state(self) -> dict:
        with self.lock:
            return self.env.unwrapped._batch.render_state(0)

    def actuator_targets(self) -> np.ndarray:
        """The driver's actuator targets (m), from the observation."""
        with self.lock:
            sl = self.mapper.layout.get("actuator_targets")
            return np.asarray(self.obs[sl], float) if sl is not None else self.mapper.actuators(self.mapper.target)

    def status(self) -> dict:
        """What the page's panel shows."""
        with self.lock:
            info = {k: v for k, v in (self.info or {}).items()}
            return {
                "task": self.task,
                "hand": self.hand_name,
                "control": self.control,
                "action_mode": self.env_kwargs.get("action_mode", self.env.unwrapped._kwargs["action_mode"]),
                "driver": self.driver,
                "source": self.source,
                "seed": self.seed,
                "steps": self.steps,
                "return": self.ret,
                "reward": self.reward,
                "terms": dict(self.terms),
                "info": info,
                "is_success": bool(info.get("is_success", False)),
                # The task's evaluation metrics, as `deltahands evaluate` computes them from an
                # episode's final info, here from this step's.
                "metrics": self._metrics(info),
                "recording": None
                if self.recorder is None
                else {"episodes": len(self.recorder.episodes), "next_seed": self.recorder.next_seed},
                "last_episode": self.last_episode,
            }

    def _metrics(self, info: dict) -> dict:
        if not info:
            return {}
        try:
            return {k: float(v) for k, v in self.entry.metrics([info]).items()}
        except (KeyError, TypeError, ValueError):  # an info without the task's keys
            return {}

    # -- recording ----------------------------------------------------------------------

    def start_recording(self, first_seed: int | None = None) -> None:
        """Record from a fresh episode seeded `first_seed` (default: the demos' first
        seed, 2,000,000); each later episode takes the next seed."""
        from .recording import Recorder

        with self.lock:
            from ._trainer import DEMO_SEED

            self.recorder = Recorder(DEMO_SEED if first_seed is None else int(first_seed))
            self.reset()

    def stop_recording(self) -> int:
        """Close the episode being recorded (kept if it has a step); returns the number
        of finished episodes. The recorder stays until saved or discarded."""
        with self.lock:
            if self.recorder is None:
                return 0
            self.recorder.end(cut=True)
            self._stopped, self.recorder = self.recorder, None
            return len(self._stopped.episodes)

    def save_recording(self, out: str = "datasets", dataset_id: str | None = None) -> dict:
        """Write the recorded episodes as a Minari dataset under `out`; returns its summary."""
        with self.lock:
            if self.recorder is not None:
                self.stop_recording()
            rec = getattr(self, "_stopped", None)
            if rec is None or not rec.episodes:
                raise ArgumentError("argument `recording`: nothing recorded yet (press Record, drive, then Save)")
            kw = dict(self.env_kwargs)
            s = rec.save(self.env, out, self.task, self.hand_name, self.control, kw, dataset_id)
            self._stopped = None
            return s
