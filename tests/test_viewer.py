"""`deltahands view`: the session the page drives, its recording, its errors, and the page
itself in a real headless Chromium (skipped, with the reason, where none is installed)."""

import os
import socket
import urllib.request

import gymnasium as gym
import numpy as np
import pytest

import deltahands as dh
from deltahands import tasks

viser = pytest.importorskip("viser", reason="the viewer needs the [view] extra (viser)")

from deltahands.viewer import Session, serve  # noqa: E402
from deltahands.viewer.app import PortInUseError  # noqa: E402
from deltahands.viewer.commands import wrist_action  # noqa: E402

TASKS = ["cube", "cap", "cloth", "cable"]


@pytest.mark.parametrize("task", TASKS)
def test_sliders_set_the_envs_actuator_targets_and_the_terms_add_up(task):
    s = Session(task, "paper-9", "actuators")
    s.set_actuator(0, 0.015)
    s.set_actuator(3, 0.004)
    for _ in range(3):
        st = s.step()
        assert sum(st["terms"].values()) == pytest.approx(st["reward"], abs=1e-5)
    a = s.actuator_targets()
    assert a[0] == pytest.approx(0.015, abs=1e-6) and a[3] == pytest.approx(0.004, abs=1e-6)
    s.set_driver("scripted")
    for _ in range(5):
        st = s.step()
        assert sum(st["terms"].values()) == pytest.approx(st["reward"], abs=1e-5)
        # The remainders are penalties; the cube's terms are all recomputed (none left).
        rest = {"cube": "other", "cap": "proximity + energy", "cloth": "reach", "cable": "reach"}[task]
        assert st["terms"].get(rest, 0.0) <= 1e-5
    assert {"seed", "steps", "return", "terms", "info", "is_success"} <= set(st)
    s.close()


def test_a_slider_takes_over_from_a_policy_where_it_left_the_hand():
    s = Session("cap", "paper-9", "actuators")
    s.set_driver("scripted")
    for _ in range(10):
        s.step()
    left = s.actuator_targets()
    assert s.set_actuator(0, 0.02) and s.driver == "teleop"
    s.step()
    a = s.actuator_targets()
    assert a[0] == pytest.approx(0.02, abs=1e-6)
    np.testing.assert_allclose(a[1:], left[1:], atol=1e-6)  # the others stay where they were
    assert not s.set_actuator(1, 0.01)  # already teleoperated


def test_delta_mode_moves_the_target_toward_the_command():
    s = Session("cap", "paper-9", "actuators", {"action_mode": "delta"})  # no drop ends it
    start = s.actuator_targets()[0]
    s.set_actuator(0, 0.02)
    s.step()
    # At most 0.1 per step of the normalised target in [-1, 1] (1 mm of the 20 mm stroke).
    assert s.actuator_targets()[0] == pytest.approx(min(0.02, start + 0.001), abs=1e-6)
    for _ in range(20):
        s.step()
    assert s.actuator_targets()[0] == pytest.approx(0.02, abs=1e-6)


def test_fingertip_and_synergy_inputs_in_each_control():
    spec = dh.HandSpec.preset("paper-9")
    a = np.full(9, 0.012)
    tips = spec.fk(a)
    for control in ("actuators", "fingertips", "synergy:circle"):
        s = Session("cap", "paper-9", control)
        for k in range(4):
            s.set_tip(k, tips[k])
        s.step()
        if control != "synergy:circle":  # a synergy reaches the targets it spans
            np.testing.assert_allclose(s.actuator_targets(), a, atol=1e-4)
        s.set_latent("circle", 1, 0.5)
        s.step()
        want = dh.Synergy("circle", spec).actuators(s.cmd_latents["circle"])
        np.testing.assert_allclose(s.actuator_targets(), want, atol=2e-4 if control == "fingertips" else 1e-6)
        if control == "synergy:circle":  # the latent is the action itself
            np.testing.assert_allclose(s.action, s.cmd_latents["circle"], atol=1e-7)


def test_a_tracker_plugs_in_through_retarget():
    spec = dh.HandSpec.preset("paper-9")
    z = np.array([0.2, 0.3, -0.1])
    X = dh.Synergy("circle", spec).targets(z)
    s = Session("cap", "paper-9", "actuators")
    s.set_tracker(lambda: X, "circle")
    s.step()
    np.testing.assert_allclose(s.actuator_targets(), dh.Synergy("circle", spec).actuators(z), atol=1e-6)


def test_the_keyboard_drives_the_wrist():
    assert wrist_action("wr", 3).tolist() == [0.0, 1.0, 1.0]
    assert wrist_action("aqs", 4).tolist() == [-1.0, -1.0, 0.0, 1.0]
    s = Session("cloth", "paper-9", "actuators")
    palm = np.asarray(s.render_state()["palm"][:3])
    s.keys = "d"
    for _ in range(5):
        s.step()
    assert s.action[-3:].tolist() == [1.0, 0.0, 0.0]
    assert np.asarray(s.render_state()["palm"])[0] > palm[0] + 0.01  # 0.1 m/s for 0.25 s


def test_bad_choices_say_what_is_allowed_and_keep_the_env():
    s = Session("cube")
    with pytest.raises(dh.UnknownNameError, match="cube"):
        s.configure("nope", "paper-9", "actuators")
    with pytest.raises(dh.UnknownNameError, match="paper-9"):
        s.configure("cube", "paper-99", "actuators")
    with pytest.raises(dh.ArgumentError, match="no hand file"):
        s.configure("cube", "/nonexistent/hand.toml", "actuators")
    with pytest.raises(dh.UnknownNameError, match="circle"):
        s.configure("cube", "paper-9", "synergy:nope")
    with pytest.raises(dh.ArgumentError, match="argument `run`"):
        s.load_run("/nonexistent/run")
    with pytest.raises(dh.ArgumentError, match="no policy loaded"):
        s.set_driver("policy")
    assert s.task == "cube" and s.step()["steps"] == 1


def test_a_dead_run_directory_is_named(tmp_path):
    s = Session("cube")
    (tmp_path / "config.yaml").write_text("env_id: DeltaHands/CubeReposition-v0\nenv: {}\n")
    with pytest.raises(dh.ArgumentError, match="policy.safetensors"):
        s.load_run(str(tmp_path))
    # A pickled model alone is refused, never unpickled; broken policy files are named.
    (tmp_path / "model.zip").write_bytes(b"not a zip")
    (tmp_path / "vecnormalize.pkl").write_bytes(b"")
    with pytest.raises(dh.ArgumentError, match="convert_run"):
        s.load_run(str(tmp_path))
    (tmp_path / "policy.json").write_text("{broken")
    (tmp_path / "policy.safetensors").write_bytes(b"")
    with pytest.raises(dh.ArgumentError, match="policy.json"):
        s.load_run(str(tmp_path))
    assert s.step()["steps"] == 1


def test_a_run_directorys_policy_plays_in_the_runs_action_space(tmp_path):
    pytest.importorskip("stable_baselines3")
    from deltahands.viewer.bench import untrained_run

    run = untrained_run("cube", str(tmp_path / "run"))
    s = Session("cloth")
    s.load_run(run)
    assert (s.task, s.driver, s.env_kwargs["action_mode"]) == ("cube", "policy", "delta")
    for _ in range(3):
        s.step()
    assert s.steps == 3 and s.action.shape == (9,)


def test_a_teleop_recording_of_five_cube_episodes_loads_and_replays_bit_identically(tmp_path):
    minari = pytest.importorskip("minari")
    s = Session("cube", "paper-9", "actuators", {"max_episode_steps": 12})
    rng = np.random.default_rng(0)
    s.start_recording()
    while s.recorder.next_seed < 2_000_005:  # the page's sliders, moved at random
        s.set_actuator(int(rng.integers(9)), float(rng.uniform(0.0, 0.02)))
        s.step()
    out = s.save_recording(str(tmp_path))
    assert out["episodes"] == 5 and out["first_seed"] == 2_000_000
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(tmp_path)
    try:
        ds = minari.load_dataset(out["dataset_id"])
        episodes = list(ds.iterate_episodes())
    finally:
        os.environ.pop("MINARI_DATASETS_PATH") if old is None else os.environ.update(MINARI_DATASETS_PATH=old)
    assert len(episodes) == 5
    entry = tasks.get("cube")
    env = gym.make(entry.id, **out["env_kwargs"])
    for k, e in enumerate(episodes):
        obs, _ = env.reset(seed=2_000_000 + k)
        np.testing.assert_array_equal(obs, e.observations[0])
        for i, a in enumerate(e.actions):
            obs, r, *_ = env.step(a)
            np.testing.assert_array_equal(obs, e.observations[i + 1])
            assert np.float32(r) == np.float32(e.rewards[i])
    # The trainer's reader takes it too (behaviour cloning from human demos).
    from deltahands.training import demos

    d = demos.load(out["path"])
    assert d.seeds == [2_000_000 + k for k in range(5)] and d.actions.shape[1] == 9


def test_a_port_in_use_is_an_error_naming_it(monkeypatch):
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        sk.listen()
        port = sk.getsockname()[1]
        with pytest.raises(PortInUseError, match=f"port {port}"):
            serve(port=port, verbose=False)
        # Taken between the check and viser's start: viser moves on silently; caught.
        import deltahands.viewer.app as app_mod

        monkeypatch.setattr(app_mod, "_check_port", lambda host, port: None)
        with pytest.raises(PortInUseError, match="viser moved to"):
            app_mod.ViewerApp(Session("cube"), port=port, verbose=False)


def test_the_server_survives_bad_input_from_the_page():
    app = serve("cube", port=0, paused=True, verbose=False)
    try:
        app.apply_choice("nope", "paper-9", "actuators")
        assert "unknown task" in app.last_error and "cube" in app.last_error
        app.apply_choice("cube", "paper-99", "actuators")
        assert "paper-9" in app.last_error
        app.load_run("/nonexistent/run")
        assert "argument `run`" in app.last_error
        assert app.session.env_kwargs["action_mode"] == "delta"  # the training config's
        app.apply_choice("cloth", "paper-5", "synergy:square")
        assert app.last_error is None and app.session.task == "cloth"
        assert len(app.g_act) == 5  # the sliders follow the hand
        with urllib.request.urlopen(app.url, timeout=10) as r:
            assert r.status == 200
    finally:
        app.close()


def test_the_cli_reports_a_dead_run_and_a_taken_port(capsys):
    from deltahands.cli import main

    assert main(["view", "--run", "/nonexistent/run", "--port", "0"]) == 2
    assert "argument `run`" in capsys.readouterr().err
    assert main(["view", "--task", "cloth", "--wrist", "--port", "0"]) == 2  # the cloth's wrist is not optional
    assert "wrist" in capsys.readouterr().err
    assert main(["view", "--task", "nope", "--port", "0"]) == 2
    assert "unknown task 'nope'; allowed: cube" in capsys.readouterr().err
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        sk.listen()
        assert main(["view", "--port", str(sk.getsockname()[1])]) == 2
        assert "not free" in capsys.readouterr().err


# -- the page in a real browser --------------------------------------------------------


def _browser_or_skip():
    from deltahands.viewer import browser

    found = browser.find()
    if isinstance(found, str):
        pytest.skip(found)
    return browser


def test_the_page_shows_the_hand_and_its_sliders_drive_the_env(tmp_path):
    browser = _browser_or_skip()
    from PIL import Image

    absolute = {"action_mode": "absolute"}
    app = serve("cube", port=0, paused=True, verbose=False, env_kwargs=absolute, datasets=str(tmp_path))
    b = browser.Browser()
    try:
        b.open(app.url)
        shown = browser.settle(b)
        x, y, w, h = b.canvas_box()
        view = shown[y : y + h, x : x + w]
        # Not blank: WebGL drew the scene (SwiftShader), not one background colour.
        colours = len(np.unique(view.reshape(-1, 3)[::7], axis=0))
        assert view.std() > 20 and colours > 200, (view.std(), colours)
        app.drawer.set_hand_visible(False)
        hidden = browser.settle(b)
        hand_px = int(np.count_nonzero(np.abs(shown.astype(int) - hidden.astype(int)).max(axis=2) > 30))
        Image.fromarray(shown).save(tmp_path / "shown.png")
        Image.fromarray(hidden).save(tmp_path / "hidden.png")
        print(
            f"browser test: {view.shape[1]}x{view.shape[0]} canvas, {colours} colours, std {view.std():.1f}; the "
            f"hand covers {hand_px} pixels ({100 * hand_px / (w * h):.1f}% of the canvas)"
        )
        assert hand_px > 0.01 * w * h, hand_px
        app.drawer.set_hand_visible(True)

        # Moving the first actuator's slider to its end through the page, then Step.
        before = app.session.actuator_targets()[0]
        from selenium.webdriver.common.keys import Keys

        # Focused, not clicked: a click would also set the value where the pointer is.
        thumb = b.reveal(b.slider("a0"))
        b.driver.execute_script("arguments[0].focus();", thumb)
        thumb.send_keys(Keys.END)
        b.wait(lambda: app.session.cmd_actuators[0] > 0.0199, 10, "the slider's value at the server")
        b.reveal(b.button("Step")).click()
        b.wait(lambda: app.session.steps >= 1, 10, "a step")
        after = app.session.actuator_targets()[0]
        print(
            f"browser test: slider a0 moved the env's actuator target from {1e3 * before:.2f} to {1e3 * after:.2f} mm"
        )
        assert after == pytest.approx(0.02, abs=1e-6) and abs(after - before) > 1e-3

        # The wrist keys: held keys reach the session through the page's script.
        from selenium.webdriver.common.action_chains import ActionChains

        b.driver.execute_script("document.activeElement && document.activeElement.blur();")
        ActionChains(b.driver).key_down("w").perform()
        b.wait(lambda: app.session.keys == "w", 10, "the held key at the server")
        ActionChains(b.driver).key_up("w").perform()
        b.wait(lambda: app.session.keys == "", 10, "the released key at the server")

        # Record, three steps, Stop and save: a dataset under the page's datasets root.
        b.reveal(b.button("Record")).click()
        b.wait(lambda: app.session.recorder is not None, 10, "the recording to start")
        for k in range(3):
            b.reveal(b.button("Step")).click()
            b.wait(lambda: app.session.steps == k + 1, 10, "a recorded step")  # noqa: B023 (called in this iteration)
        b.reveal(b.button("Stop and save")).click()
        path = tmp_path / "deltahands" / "teleop-cube-paper-9-actuators-v0"
        b.wait(lambda: (path / "deltahands.json").is_file(), 20, "the saved dataset")
        assert app.last_error is None
    finally:
        b.close()
        app.close()
