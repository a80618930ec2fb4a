"""The viewer in a real browser: headless Chromium (Debian's ``chromium`` and
``chromium-driver``, driven by selenium) opens it, waits for the scene and screenshots it; the
pixels must show the terrain and the robot.

Each is told by colours only it has (the surfaces' palette; the orange of the robot's hip
motors), and proven to be it by hiding it from the server and seeing those pixels go. Skipped,
with the reason, where no browser is installed (the README says how to install one).
"""

from __future__ import annotations

import io
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from omnijump.robot import Robot
from omnijump.view import Viewer, load_view_input, start_viewer
from omnijump.view.scene import SURFACE_COLOURS

SCENE = Path(__file__).parent.parent / "scenes" / "lateral-jump.yaml"
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
CHROMEDRIVER = shutil.which("chromedriver")
WAIT_S = 90.0  # software WebGL on a busy 2-core machine: the first frame can take a while

try:
    import selenium  # noqa: F401

    HAVE_SELENIUM = True
except ImportError:  # pragma: no cover - the test extra installs it
    HAVE_SELENIUM = False

pytestmark = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None or not HAVE_SELENIUM,
    reason="no headless browser: install Debian's chromium and chromium-driver "
    "(apt-get install -y chromium chromium-driver) and selenium (the test extra)",
)


def hue_saturation(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hue (deg) and saturation (0..1) of RGB pixels: lighting scales and whitens a colour
    but keeps its hue."""
    px = np.asarray(rgb, dtype=float).reshape(-1, 3) / 255.0
    top, low = px.max(axis=1), px.min(axis=1)
    span = np.maximum(top - low, 1e-9)
    r, g, b = px.T
    hue = np.select(
        [top == r, top == g], [((g - b) / span) % 6, (b - r) / span + 2], (r - g) / span + 4
    )
    return 60.0 * hue, np.where(top > 0, (top - low) / np.maximum(top, 1e-9), 0.0)


def _hue_near(hue: np.ndarray, target_deg: float, tol_deg: float) -> np.ndarray:
    return np.abs((hue - target_deg + 180.0) % 360.0 - 180.0) <= tol_deg


def robot_pixels(rgb: np.ndarray) -> int:
    """Pixels of the hip motors' orange-red (MJCF rgba 0.8 0.2 0.1: hue 9 deg), which
    nothing else in the viewer has (the page's orange notice is 27 deg)."""
    hue, sat = hue_saturation(rgb)
    return int(np.count_nonzero(_hue_near(hue, 9.0, 9.0) & (sat > 0.5)))


def terrain_pixels(rgb: np.ndarray) -> int:
    """Pixels of one of the surfaces' hues (the white page and grey boxes have none)."""
    hue, sat = hue_saturation(rgb)
    near = np.zeros(hue.shape, dtype=bool)
    for colour in SURFACE_COLOURS:
        (h,), _ = hue_saturation(np.array([colour], dtype=float))
        near |= _hue_near(hue, float(h), 8.0)
    return int(np.count_nonzero(near & (sat > 0.2)))


@pytest.fixture()
def viewer(robot: Robot) -> Iterator[Viewer]:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    v = start_viewer(robot, load_view_input(robot, SCENE), port)
    yield v
    v.close()


@pytest.fixture()
def browser() -> Iterator[Any]:
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = str(CHROMIUM)
    for arg in (
        "--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=800,600",
        # WebGL without a GPU: Chromium's software rasteriser (a small window: it draws
        # every frame on the CPU).
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
    ):  # fmt: skip
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def screenshot(driver: Any) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))


def wait_for(driver: Any, ok: Callable[[np.ndarray], bool]) -> np.ndarray:
    """Screenshots until ``ok`` holds for two in a row (the scene drawn and settled)."""
    deadline = time.monotonic() + WAIT_S
    last_ok = False
    while True:
        shot = screenshot(driver)
        if ok(shot) and last_ok:
            return shot
        last_ok = ok(shot)
        if time.monotonic() > deadline:
            Image.fromarray(shot).save(Path("/tmp") / "omnijump_view_browser_failed.png")
            pytest.fail(
                f"the scene did not appear in {WAIT_S:.0f} s: robot {robot_pixels(shot)} "
                f"px, terrain {terrain_pixels(shot)} px (screenshot in /tmp)"
            )
        time.sleep(0.5)


def set_visible(viewer: Viewer, prefix: str, visible: bool) -> None:
    for name, handle in viewer.scene.nodes.items():
        if name.startswith(prefix):
            handle.visible = visible


def test_the_browser_draws_the_terrain_and_the_robot(viewer: Viewer, browser: Any) -> None:
    browser.get(viewer.url)
    assert "viser" in browser.page_source.lower() or browser.title
    shot = wait_for(browser, lambda s: robot_pixels(s) > 100 and terrain_pixels(s) > 10_000)
    robot_px, terrain_px = robot_pixels(shot), terrain_pixels(shot)
    # Those pixels are the robot's: hidden on the server, they go from the page.
    set_visible(viewer, "/robot/", False)
    hidden = wait_for(browser, lambda s: robot_pixels(s) < 0.5 * robot_px)
    assert terrain_pixels(hidden) > 0.9 * terrain_px
    set_visible(viewer, "/robot/", True)
    # And these the terrain's.
    set_visible(viewer, "/terrain/surfaces/", False)
    bare = wait_for(browser, lambda s: terrain_pixels(s) < 0.2 * terrain_px)
    assert robot_pixels(bare) > 0.5 * robot_px
