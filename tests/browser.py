"""Drive viser pages in Debian's Chromium (headless, software WebGL) from pytest.

Playwright's own browser download does not work offline here, so the harness launches the
system Chromium through `executable_path`; playwright gives every launch a fresh temporary
`--user-data-dir` itself (it refuses one in `args`). World <-> pixel conversion uses the
camera pose the client reports to the server, so clicks land where a test means them to.
"""

from __future__ import annotations

import io
import math
import os
import re
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
import viser
from numpy.typing import NDArray
from PIL import Image
from playwright.sync_api import Browser, FloatRect, Page, Playwright, ViewportSize

T = TypeVar("T")

CHROMIUM = Path(os.environ.get("MEDAGV_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # Chromium 156 renders WebGL through ANGLE + SwiftShader (Vulkan) even without these;
    # they pin that choice and keep it allowed once Chromium stops falling back silently.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
)
VIEWPORT: ViewportSize = {"width": 1000, "height": 700}

# Overlays that are not the 3D view: notifications ("software WebGL" among them), the
# floating control panel and its tooltips. Hidden only while a screenshot is taken.
_OVERLAY_CSS = (
    ".mantine-Notifications-root, .mantine-Paper-root, .mantine-Tooltip-tooltip"
    " { visibility: hidden !important; }"
)
_HIDE_OVERLAYS = """(css) => {
  const style = document.createElement('style');
  style.id = 'medagv-hide-overlays';
  style.textContent = css;
  document.head.appendChild(style);
}"""
_SHOW_OVERLAYS = "() => document.getElementById('medagv-hide-overlays')?.remove()"
_ELEMENT_AT = """([u, v]) => {
  const el = document.elementFromPoint(u, v);
  if (!el) return 'nothing';
  return el.tagName === 'CANVAS' ? 'CANVAS' : el.outerHTML.slice(0, 120);
}"""
_PANEL_HEIGHT = """() => {
  const panel = document.querySelector('[data-testid=floating-panel]');
  return panel ? panel.getBoundingClientRect().height : 0;
}"""
_CANVAS_BOX = """() => {
  let best = null, area = 0;
  for (const c of document.querySelectorAll('canvas')) {
    const r = c.getBoundingClientRect();
    if (r.width * r.height > area) { area = r.width * r.height; best = r; }
  }
  return best && {x: best.x, y: best.y, width: best.width, height: best.height};
}"""


def launch_browser(playwright: Playwright) -> Browser:
    """Start headless Chromium; raises FileNotFoundError naming the fix if it is missing."""
    if not CHROMIUM.is_file():
        raise FileNotFoundError(
            f"Chromium not found at {CHROMIUM}: install it with `apt-get install -y chromium` "
            "or point MEDAGV_CHROMIUM at a Chromium binary (never `playwright install`)"
        )
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=list(CHROMIUM_ARGS))


def wait_for(predicate: Callable[[], T], timeout: float, what: str, poll: float = 0.05) -> T:
    """Poll until `predicate()` is truthy and return it; AssertionError naming `what` otherwise."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(poll)


def _camera_ready(client: viser.ClientHandle, server: viser.ViserServer) -> bool:
    """The client has reported a camera that looks straight down (the server's initial view,
    or the one it fitted to this client's canvas) and has not moved for 0.7 s."""
    try:
        wxyz, stamp = client.camera.wxyz, client.camera.update_timestamp
    except AssertionError:  # no camera report yet
        return False
    forward = viser.transforms.SO3(np.asarray(wxyz)).as_matrix()[:, 2]
    return bool(forward[2] < -0.99 and time.time() - stamp > 0.7)


def open_viser(
    page: Page,
    port: int,
    server: viser.ViserServer,
    timeout: float = 20.0,
    collapse_panel: bool = True,
    fixed_dpr: float | None = 1.0,
) -> viser.ClientHandle:
    """Load the viser client, wait for its canvas, a live websocket and the new client's camera
    to settle looking down, and return that client.

    `collapse_panel` folds the floating control panel to its title bar: with its scene tree
    it otherwise covers the right side of the canvas and swallows clicks there.
    `fixed_dpr` pins the canvas's pixel ratio (viser's `?fixedDpr=` URL setting; None leaves
    it adaptive): viser's client lowers it to 0.875-0.75 after a run of slow frames (App.tsx,
    AdaptiveDprMonitor), on a loaded machine at any moment, and raises it only after fast
    ones, which blurs thin lines and grid lines: pixels compared before and after a heavy
    update (a re-sent image) then differ though the scene does not.
    """
    known = set(server.get_clients())
    query = "" if fixed_dpr is None else f"?fixedDpr={fixed_dpr}"
    page.goto(f"http://127.0.0.1:{port}/{query}", timeout=timeout * 1000)
    page.wait_for_selector("canvas", state="attached", timeout=timeout * 1000)
    page.wait_for_selector(".tabler-icon-cloud-check", timeout=timeout * 1000)
    if collapse_panel:
        page.locator("[data-testid=floating-panel] .tabler-icon-minus").first.click()
        wait_for(
            lambda: page.evaluate(_PANEL_HEIGHT) < 80, timeout, "the control panel to collapse"
        )

    def new_ready_client() -> viser.ClientHandle | None:
        for cid, client in server.get_clients().items():
            if cid not in known and _camera_ready(client, server):
                return client
        return None

    client = wait_for(new_ready_client, timeout, "the page's camera to settle on the top view")
    assert isinstance(client, viser.ClientHandle)
    return client


def canvas_box(page: Page) -> FloatRect:
    """The 3D canvas's bounding box in CSS pixels (viser also has a 0x0 helper canvas)."""
    box = page.evaluate(_CANVAS_BOX)
    if not box or box["width"] == 0:
        raise AssertionError("no visible canvas on the page")
    return box


def canvas_pixels(page: Page, hide_overlays: bool = True) -> NDArray[np.uint8]:
    """A screenshot of the canvas area as an `(H, W, 3)` array, overlays hidden by default."""
    if hide_overlays:
        page.evaluate(_HIDE_OVERLAYS, _OVERLAY_CSS)
    try:
        png = page.screenshot(clip=canvas_box(page), animations="disabled")
    finally:
        if hide_overlays:
            page.evaluate(_SHOW_OVERLAYS)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def save_canvas(page: Page, path: str | Path) -> None:
    """Write the canvas screenshot (overlays hidden) to `path`, for a human to look at."""
    Image.fromarray(canvas_pixels(page)).save(path)


def canvas_is_blank(page: Page, tolerance: int = 12, max_fraction: float = 0.01) -> bool:
    """Nearly one colour: under `max_fraction` of pixels differ from the median colour by more
    than `tolerance` levels (the corner axes gizmo alone stays under 1%)."""
    pixels = canvas_pixels(page).astype(np.int16)
    median = np.median(pixels.reshape(-1, 3), axis=0)
    off = np.abs(pixels - median).max(axis=2) > tolerance
    return bool(off.mean() < max_fraction)


def world_to_canvas(
    client: viser.ClientHandle, page: Page, x: float, y: float, z: float = 0.0
) -> tuple[float, float]:
    """Page pixel (CSS px) where world point (x, y, z) appears in this client's view.

    Viser reports the camera OpenCV-style: R = wxyz maps camera to world, +z looks, +y down.
    """
    camera = client.camera
    rotation = viser.transforms.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = rotation.T @ (np.array([x, y, z]) - np.asarray(camera.position))
    if p[2] <= 0:
        raise ValueError(f"({x}, {y}, {z}) is behind the camera")
    tan_half = math.tan(camera.fov / 2)
    box = canvas_box(page)
    u = p[0] / p[2] / (tan_half * box["width"] / box["height"])
    v = p[1] / p[2] / tan_half
    return box["x"] + (0.5 + 0.5 * u) * box["width"], box["y"] + (0.5 + 0.5 * v) * box["height"]


def _assert_canvas_at(page: Page, u: float, v: float) -> None:
    """Fail clearly when a pixel is covered by the control panel or a notification."""
    tag = page.evaluate(_ELEMENT_AT, [u, v])
    if tag != "CANVAS":
        raise AssertionError(f"page pixel ({u:.0f}, {v:.0f}) is covered by {tag}, not the canvas")


def click_world(page: Page, client: viser.ClientHandle, x: float, y: float) -> None:
    """Click the floor at world (x, y)."""
    u, v = world_to_canvas(client, page, x, y)
    _assert_canvas_at(page, u, v)
    page.mouse.click(u, v)


def drag_world(
    page: Page,
    client: viser.ClientHandle,
    start: tuple[float, float, float],
    end: tuple[float, float, float],
    steps: int = 4,
) -> None:
    """Press at world point `start`, move to `end` in `steps` moves, release. Points are
    (x, y, z): grab a body at its height to hit it. Each move waits for the busy software
    renderer to take the event (~0.25 s), which also spaces them beyond viser's ~20 Hz drag
    sampling; more steps only cost time."""
    sx, sy = world_to_canvas(client, page, *start)
    ex, ey = world_to_canvas(client, page, *end)
    _assert_canvas_at(page, sx, sy)
    _assert_canvas_at(page, ex, ey)
    page.mouse.move(sx, sy)
    page.mouse.down()
    for i in range(1, steps + 1):
        t = i / steps
        page.mouse.move(sx + t * (ex - sx), sy + t * (ey - sy))
    page.mouse.up()


def bytes_sent(port: int) -> int:
    """Bytes the server has sent on its established connections from `port` (`ss -tinH`):
    read before and after an action for what the browsers received meanwhile."""
    return sum(bytes_sent_by_peer(port).values())


def bytes_sent_by_peer(port: int) -> dict[str, int]:
    """`bytes_sent` per established connection from `port`, keyed by the peer's address and
    port: what each browser (each of its connections) has received so far."""
    out = subprocess.run(
        ["ss", "-tinH", "state", "established", f"( sport = :{port} )"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    sent: dict[str, int] = {}
    peer = ""
    for line in out.splitlines():
        if line and not line[0].isspace():
            peer = line.split()[-1]  # Recv-Q Send-Q Local:Port Peer:Port
        found = re.search(r"bytes_sent:(\d+)", line)
        if found and peer:
            sent[peer] = int(found.group(1))
    return sent
