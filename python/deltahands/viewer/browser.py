"""Headless Chromium on the viewer's page, for the browser test, the docs' screenshots and
the frame-rate benchmark: the distribution's ``chromium`` and ``chromedriver`` driven by
Selenium (never a browser that Selenium Manager would download).

Headless WebGL renders blank without a GPU unless the browser falls back to SwiftShader,
Chromium's CPU renderer: `FLAGS` asks for it.
"""

from __future__ import annotations

import io
import os
import shutil
import time

import numpy as np

#: Chromium's flags: headless, SwiftShader's WebGL on the CPU, a fixed window size.
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--window-size=1280,800",
    "--hide-scrollbars",
)


def find() -> tuple[str, str] | str:
    """(chromium, chromedriver) paths, or why they cannot be used (a reason to skip)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install 'deltahands[dev]')"
    chrome = next(
        (
            p
            for p in (
                os.environ.get("DELTAHANDS_CHROMIUM"),
                shutil.which("chromium"),
                shutil.which("chromium-browser"),
                shutil.which("google-chrome"),
            )
            if p
        ),
        None,
    )
    driver = next(
        (
            p
            for p in (os.environ.get("DELTAHANDS_CHROMEDRIVER"), shutil.which("chromedriver"), "/usr/bin/chromedriver")
            if p and os.path.exists(p)
        ),
        None,
    )
    if chrome is None or driver is None:
        return "no Chromium and chromedriver (apt-get install chromium chromium-driver; .ci/run does)"
    return chrome, driver


class Browser:
    """One headless Chromium window."""

    def __init__(self, width: int = 1280, height: int = 800):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        found = find()
        if isinstance(found, str):
            raise RuntimeError(found)
        chrome, driver = found
        opts = webdriver.ChromeOptions()
        opts.binary_location = chrome
        for f in FLAGS:
            opts.add_argument(f if not f.startswith("--window-size") else f"--window-size={width},{height}")
        self.driver = webdriver.Chrome(service=Service(executable_path=driver), options=opts)
        self.driver.set_window_size(width, height)

    def open(self, url: str, timeout: float = 30.0) -> None:
        """Load the page and wait until its panel and its 3D canvas are there."""
        self.driver.get(url)
        self.wait_for_text("reward term", timeout)
        self.wait(
            lambda: self.driver.execute_script("return document.querySelectorAll('canvas').length > 0"),
            timeout,
            "the 3D canvas",
        )

    def wait(self, cond, timeout: float = 20.0, what: str = "the page"):
        t = time.monotonic()
        while time.monotonic() - t < timeout:
            try:
                v = cond()
            except Exception:  # noqa: BLE001 - the page is still building
                v = None
            if v:
                return v
            time.sleep(0.1)
        raise TimeoutError(f"waited {timeout:.0f} s for {what}")

    def wait_for_text(self, text: str, timeout: float = 20.0) -> None:
        self.wait(lambda: text in self.driver.find_element("tag name", "body").text, timeout, repr(text))

    def screenshot(self) -> np.ndarray:
        """The window as an (h, w, 3) uint8 array."""
        from PIL import Image

        return np.asarray(Image.open(io.BytesIO(self.driver.get_screenshot_as_png())).convert("RGB"))

    def canvas_box(self) -> tuple[int, int, int, int]:
        """The 3D canvas's (x, y, w, h) in screenshot pixels."""
        r = self.driver.execute_script(
            "const c=[...document.querySelectorAll('canvas')].sort((a,b)=>b.width*b.height-a.width*a.height)[0]"
            ".getBoundingClientRect(); return [c.x,c.y,c.width,c.height, window.devicePixelRatio];"
        )
        d = r[4]
        return int(r[0] * d), int(r[1] * d), int(r[2] * d), int(r[3] * d)

    def slider(self, label: str):
        """The thumb (role=slider) of the slider labelled `label`."""
        xpath = f"//*[normalize-space(text())='{label}']/ancestor::*[.//*[@role='slider']][1]//*[@role='slider']"
        return self.wait(lambda: self.driver.find_element("xpath", xpath), 10.0, f"slider {label!r}")

    def reveal(self, element):
        """Scroll `element` into the middle of the panel (the panel scrolls, not the page)."""
        self.driver.execute_script("arguments[0].scrollIntoView({block: 'center'});", element)
        time.sleep(0.3)
        return element

    def button(self, label: str):
        return self.wait(
            lambda: self.driver.find_element(
                "xpath", f"//button[.//*[normalize-space(text())='{label}'] or normalize-space(text())='{label}']"
            ),
            10.0,
            f"button {label!r}",
        )

    def close(self) -> None:
        try:
            self.driver.quit()
        except Exception:  # noqa: BLE001
            pass


def settle(browser: Browser, seconds: float = 1.0, timeout: float = 20.0) -> np.ndarray:
    """A screenshot once two taken `seconds` apart agree (the scene has arrived and drawn)."""
    a = browser.screenshot()
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        time.sleep(seconds)
        b = browser.screenshot()
        if a.shape == b.shape and np.count_nonzero(np.any(a != b, axis=2)) < 50:
            return b
        a = b
    return a


def dismiss_notifications(browser: Browser) -> None:
    """Close the page's notifications (viser warns that WebGL runs in software)."""
    browser.driver.execute_script(
        "document.querySelectorAll('.mantine-Notification-closeButton, [class*=\"Notification\"] button').forEach(b "
        "=> b.click());"
    )
    time.sleep(0.5)


def main(argv=None) -> int:
    """``python -m deltahands.viewer.browser TASK OUT.png [--run RUN_DIR] [--steps N]``: a
    screenshot of the view after N control steps (how docs/images/viewer_*.png are made)."""
    import argparse

    from PIL import Image

    from . import serve

    p = argparse.ArgumentParser(prog="python -m deltahands.viewer.browser")
    p.add_argument("task")
    p.add_argument("out")
    p.add_argument("--run")
    p.add_argument(
        "--driver", default=None, help="teleop, scripted or policy (default: policy with --run, else scripted)"
    )
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--seed", type=int, default=1_000_000)
    a = p.parse_args(argv)
    app = serve(a.task, run=a.run, port=0, paused=True, seed=a.seed, verbose=False)
    b = Browser()
    try:
        app.session.set_driver(a.driver or ("policy" if a.run else "scripted"))
        b.open(app.url)
        for _ in range(a.steps):
            app.session.step()
        app._dirty = True
        dismiss_notifications(b)
        Image.fromarray(settle(b)).save(a.out)
        print(f"{a.out}: {app.session.task} after {a.steps} steps, seed {a.seed}")
    finally:
        b.close()
        app.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
