"""Headless-Chromium harness for end-to-end tests of viser GUIs (a helper module, not a test file).

Drives Debian's /usr/bin/chromium through playwright's ``executable_path``, so nothing downloads a browser at run
time; `scripts/install-system-deps.sh` installs chromium and the ``test`` extra installs playwright. A test that
needs the browser calls `require_browser()` (``browser_page`` does it too): without chromium or playwright it skips
with the reason instead of failing.

The selectors come from viser 1.x's client (Mantine components), read from its DOM, not guessed:

- every labelled GUI input renders ``<label for=UUID>LABEL</label>`` and its control carries ``id=UUID`` (slider
  root div, number ``<input>``, checkbox ``<input>``, dropdown combobox ``<input>``), except a text input, which is
  the ``<input>`` / ``<textarea>`` in the label's row; a slider's thumb inside its root is ``[role=slider]`` with
  ``aria-valuenow/min/max``;
- a GUI button is ``<button id=UUID>`` whose text is the label (no ``<label>`` element);
- the websocket is connected while the panel header shows the ``.tabler-icon-cloud-check`` icon;
- the 3D view is the ``canvas[data-engine^="three.js"]``, kept at opacity 0.05 until the environment map has loaded
  and then faded in to 1; viser exposes ``window.__viserMutable`` (``canvas``,
  ``nodeRefFromName``: mounted scene nodes by name) and ``window.__viserTestpoints.rendererInfo`` (three.js
  ``renderer.info``, whose ``render.frame`` counts rendered frames) for end-to-end tests.

Example::

    with browser_page(f"http://127.0.0.1:{port}", screenshot_dir=tmp_path / "shots") as page:
        wait_for_viser_scene(page, nodes=["/box"])
        screenshot_not_blank(page, tmp_path / "shots" / "scene.png")
        click_button(page, "Run"); set_slider(page, "Speed", 4.0)
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import signal
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import cv2
import numpy as np
import pytest

if TYPE_CHECKING:
    from playwright.sync_api import Locator, Page

T = TypeVar("T")

# The flags: no network chatter or updates, a throwaway profile, and SwiftShader WebGL so three.js renders on
# a machine without a GPU (viser shows a "Software WebGL" notice then, which is expected).
CHROMIUM_ARGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
)
CHROMIUM_CANDIDATES: tuple[str, ...] = ("/usr/bin/chromium", "/usr/bin/chromium-browser")

# JS: the three.js canvas has a drawing buffer, the websocket is up, the canvas has faded in (viser holds it at
# opacity 0.05 until its environment map is loaded: a screenshot before would show an empty scene), and the wanted
# scene nodes are mounted.
_JS_SCENE_READY = """(nodes) => {
  const m = window.__viserMutable;
  const canvas = m && m.canvas;
  if (!canvas || canvas.width < 16 || canvas.height < 16) return false;
  if (!document.querySelector('.tabler-icon-cloud-check')) return false;
  if (parseFloat(canvas.style.opacity || '1') < 0.999) return false;
  const mounted = m.nodeRefFromName || {};
  return nodes.every((n) => mounted[n] != null);
}"""
_JS_FRAME = "() => window.__viserTestpoints?.rendererInfo?.render?.frame ?? -1"


def find_chromium() -> str | None:
    """The Chromium binary to drive: $ROBOPAINT_CHROMIUM if set, else Debian's, else one on PATH."""
    override = os.environ.get("ROBOPAINT_CHROMIUM")
    if override:
        return override if os.access(override, os.X_OK) else None
    for path in CHROMIUM_CANDIDATES:
        if os.access(path, os.X_OK):
            return path
    return shutil.which("chromium")


def require_browser() -> str:
    """Chromium's path, or skip the calling test with why (no browser, or no playwright)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    chromium = find_chromium()
    if chromium is None:
        pytest.skip("chromium is not installed (bash scripts/install-system-deps.sh)")
    return chromium


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now, for an in-process viser server."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def poll_until(fn: Callable[[], T], timeout_s: float = 10.0, what: str = "condition", interval_s: float = 0.05) -> T:
    """Poll fn until it returns something truthy (server-side effects arrive asynchronously over the websocket)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = fn()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.1f} s waiting for {what} (last value: {value!r})")
        time.sleep(interval_s)


def chromium_pids(user_data_dir: Path | None = None) -> list[int]:
    """Live Chromium processes: those whose command line names user_data_dir (one launch's), or all by name.

    Zombies are left out: a closed browser's children are reparented to init and linger as zombies until it reaps
    them, which `pgrep chromium` still lists but which hold nothing.
    """
    needle = str(user_data_dir).encode() if user_data_dir is not None else None
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            state = (entry / "stat").read_text().rsplit(") ", 1)[1].split(" ", 1)[0]
            if state == "Z":
                continue
            if needle is None:
                name = (entry / "comm").read_text().strip()
                hit = name.startswith(("chromium", "chrome"))
            else:
                hit = needle in (entry / "cmdline").read_bytes()
        except (OSError, IndexError):
            continue
        if hit:
            pids.append(int(entry.name))
    return pids


def _reap(user_data_dir: Path, timeout_s: float = 5.0) -> list[int]:
    """Wait for this launch's Chromium processes to exit; SIGKILL stragglers and return their pids."""
    deadline = time.monotonic() + timeout_s
    while (pids := chromium_pids(user_data_dir)) and time.monotonic() < deadline:
        time.sleep(0.05)
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return pids


@contextlib.contextmanager
def browser_page(
    url: str,
    *,
    screenshot_dir: Path,
    viewport: tuple[int, int] = (1280, 800),
    timeout_s: float = 60.0,
    user_data_dir: Path | None = None,
    extra_args: Sequence[str] = (),
) -> Iterator[Page]:
    """Open url in a fresh headless Chromium and yield its page; always close the browser, even on failure.

    screenshot_dir receives console.txt (the page's console and errors) and, when the block raises, failure.png:
    what a failed CI run needs to be understood. The profile is a new temp dir, removed after, unless user_data_dir
    names one (new or empty; kept), e.g. to find this browser's processes with `chromium_pids`. Raises if Chromium
    processes outlive the close (after killing them). ``extra_args``: more Chromium switches (e.g.
    ``--host-resolver-rules=MAP evil.example 127.0.0.1`` for a page on another origin).
    """
    chromium = require_browser()
    from playwright.sync_api import sync_playwright

    screenshot_dir.mkdir(parents=True, exist_ok=True)
    own_profile = user_data_dir is None
    if user_data_dir is None:
        user_data_dir = Path(tempfile.mkdtemp(prefix="robopaint_chromium_"))
    else:
        user_data_dir.mkdir(parents=True, exist_ok=True)
        if any(user_data_dir.iterdir()):
            raise ValueError(f"user_data_dir {user_data_dir} is not empty: the profile must be fresh")
    console: list[str] = []
    leftovers: list[int] = []
    try:
        with sync_playwright() as pw:
            t0 = time.monotonic()
            context = pw.chromium.launch_persistent_context(
                str(user_data_dir),
                executable_path=chromium,
                headless=True,
                args=[*CHROMIUM_ARGS, *extra_args],
                viewport={"width": viewport[0], "height": viewport[1]},
                # Debian's Chromium keeps its crash-report database under $XDG_CONFIG_HOME, not the profile: pointing
                # that into the temp dir keeps ~/.config untouched and names the dir on every process it starts.
                env={**os.environ, "XDG_CONFIG_HOME": str(user_data_dir / "xdg-config")},
            )
            try:
                print(f"[browser] chromium launched in {time.monotonic() - t0:.2f} s")
                page = context.pages[0] if context.pages else context.new_page()
                page.set_default_timeout(timeout_s * 1000)
                page.on("console", lambda m: console.append(f"{m.type}: {m.text}"))
                page.on("pageerror", lambda e: console.append(f"pageerror: {e}"))
                page.goto(url, wait_until="domcontentloaded")
                try:
                    yield page
                except BaseException:
                    with contextlib.suppress(Exception):
                        page.screenshot(path=str(screenshot_dir / "failure.png"), timeout=10_000)
                        print(f"[browser] failure screenshot: {screenshot_dir / 'failure.png'}")
                    raise
            finally:
                with contextlib.suppress(Exception):
                    context.close()
                leftovers = _reap(user_data_dir)
    finally:
        (screenshot_dir / "console.txt").write_text("\n".join(console) + "\n")
        if not leftovers:
            leftovers = _reap(user_data_dir, timeout_s=0.0)
        if own_profile:
            shutil.rmtree(user_data_dir, ignore_errors=True)
    if leftovers:
        raise AssertionError(f"chromium processes outlived the browser's close (killed): {leftovers}")


def wait_for_viser_scene(page: Page, timeout_s: float = 60.0, *, nodes: Sequence[str] = ()) -> float:
    """Wait until viser's page is connected and has drawn its scene; return the seconds waited.

    Ready means: the three.js canvas has a drawing buffer, the websocket is connected, the canvas has faded in (the
    environment map is loaded), every name in nodes (e.g. "/box") is mounted in the three.js scene, and two more frames
    were rendered after that (viser renders on demand, so mounted is not yet drawn). On SwiftShader the environment
    map dominates: expect several seconds.
    """
    t0 = time.monotonic()
    page.wait_for_function(_JS_SCENE_READY, arg=list(nodes), timeout=timeout_s * 1000)
    frame = int(page.evaluate(_JS_FRAME))
    remaining_ms = max(1000.0, (timeout_s - (time.monotonic() - t0)) * 1000)
    if frame >= 0:
        page.evaluate("() => window.__viserMutable.requestRender?.()")  # don't wait for the 1 Hz idle heartbeat
        page.wait_for_function(f"() => ({_JS_FRAME})() >= {frame + 2}", timeout=remaining_ms)
    else:  # an older client without the testpoint: let a couple of animation frames pass instead.
        page.evaluate("() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return time.monotonic() - t0


def _decode_png(png: bytes) -> np.ndarray:
    """PNG bytes to an (H, W, 3) RGB uint8 array."""
    bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("not a decodable PNG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def screenshot(page: Page, path: Path) -> np.ndarray:
    """Screenshot the page to path (PNG, path printed for the log) and return it as (H, W, 3) RGB."""
    path.parent.mkdir(parents=True, exist_ok=True)
    img = _decode_png(page.screenshot(path=str(path)))
    print(f"[browser] screenshot: {path}")
    return img


def screenshot_not_blank(page: Page, path: Path) -> np.ndarray:
    """`screenshot`, failing (after saving it, to look at) when the page is near-uniform; returns the image."""
    img = screenshot(page, path)
    assert_not_blank(img)
    return img


def scene_image(page: Page, path: Path | None = None) -> np.ndarray:
    """The three.js canvas alone (no GUI panel on top) as (H, W, 3) RGB, so a check sees the 3D scene itself.

    viser creates its WebGL context with preserveDrawingBuffer, so toDataURL returns the last rendered frame.
    """
    data_url = page.evaluate("() => window.__viserMutable.canvas.toDataURL('image/png')")
    import base64

    png = base64.b64decode(data_url.split(",", 1)[1])
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(png)
        print(f"[browser] scene image: {path}")
    img = _decode_png(png)
    return img


def image_stats(img: np.ndarray) -> tuple[float, int]:
    """(std of the pixel values, number of distinct colours): what tells a rendered page from a blank one."""
    img = np.asarray(img)
    channels = img.reshape(img.shape[0], img.shape[1], -1)[..., :3].astype(np.uint32)
    packed = np.zeros(channels.shape[:2], np.uint32)
    for c in range(channels.shape[-1]):  # one integer per colour: 1-D unique is far faster than unique(axis=0)
        packed = (packed << 8) | channels[..., c]
    return float(channels.std()), int(np.unique(packed).size)


def assert_not_blank(img: np.ndarray, *, min_std: float = 3.0, min_colours: int = 16) -> None:
    """Fail when img is near-uniform (an empty page, a black or white canvas): too little spread or too few colours."""
    std, colours = image_stats(img)
    if std < min_std or colours < min_colours:
        raise AssertionError(
            f"image looks blank: pixel std {std:.2f} (need >= {min_std}), {colours} distinct colours "
            f"(need >= {min_colours}), shape {img.shape}"
        )


def _exact(label: str) -> re.Pattern[str]:
    """Whole-text match for a label, so "Speed" does not also find "Speed limit"."""
    return re.compile(rf"^\s*{re.escape(label)}\s*$")


def gui_control(page: Page, label: str) -> Locator:
    """The control of the labelled viser GUI input (element with id = the label's for=), visible and unique."""
    labels = page.locator("label[for]").filter(has_text=_exact(label))
    labels.first.wait_for(state="attached")
    if (n := labels.count()) != 1:
        raise AssertionError(f"{n} viser GUI labels read {label!r}; need exactly one")
    uuid = labels.get_attribute("for")
    assert uuid is not None
    by_id = page.locator(f'[id="{uuid}"]')
    if by_id.count():
        return by_id
    # viser's text inputs carry no id: the input or textarea in the label's row
    row = labels.locator("xpath=ancestor::div[2]/..")
    return row.locator("input, textarea").first


def click_button(page: Page, label: str) -> None:
    """Click the viser GUI button whose text is label (viser sends the click to the server on release)."""
    page.locator("button[id]").filter(has_text=_exact(label)).click()


def _slider_state(thumb: Locator) -> tuple[float, float, float]:
    """(value, min, max) from the slider thumb's ARIA attributes."""
    now, lo, hi = (float(thumb.get_attribute(a) or "nan") for a in ("aria-valuenow", "aria-valuemin", "aria-valuemax"))
    return now, lo, hi


def _settled_value(thumb: Locator, before: float, timeout_ms: float = 2000.0) -> float:
    """The thumb's value once it differs from before (React re-renders after the input), or before if it never does."""
    with contextlib.suppress(Exception):
        thumb.page.wait_for_function(
            "([el, v]) => parseFloat(el.getAttribute('aria-valuenow')) !== v",
            arg=[thumb.element_handle(), before],
            timeout=timeout_ms,
        )
    return _slider_state(thumb)[0]


def set_slider(page: Page, label: str, value: float, *, max_keys: int = 500) -> float:
    """Move the labelled slider to value as a user would; return the value it shows.

    Clicks the track at value's fraction (gets close in one step whatever the range), then nudges the thumb with
    ArrowLeft/ArrowRight (one step each) until it shows value; Home/End for the ends. Each input sends the new value to
    the server, so the callbacks may also see the intermediate values.
    """
    root = gui_control(page, label)
    thumb = root.locator('[role="slider"]')
    now, lo, hi = _slider_state(thumb)
    if not lo <= value <= hi:
        raise ValueError(f"slider {label!r} spans [{lo}, {hi}]; {value} is outside")
    tol = 1e-9 * max(1.0, abs(hi - lo))

    def reached(v: float) -> bool:
        return math.isclose(v, value, rel_tol=1e-6, abs_tol=tol)

    if reached(now):
        return now
    if reached(lo) or reached(hi):
        thumb.press("Home" if reached(lo) else "End")
        return _settled_value(thumb, now)
    box = root.locator(".mantine-Slider-track").bounding_box()
    if box is None:
        raise AssertionError(f"slider {label!r} is not visible")
    frac = (value - lo) / (hi - lo)
    page.mouse.click(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
    now = _settled_value(thumb, now)
    thumb.focus()
    for _ in range(max_keys):
        if reached(now):
            return now
        before = now
        thumb.press("ArrowRight" if now < value else "ArrowLeft")
        now = _settled_value(thumb, before)
        if now == before or (before < value < now) or (now < value < before):
            raise AssertionError(f"slider {label!r} cannot show {value}: a step goes {before} -> {now}")
    raise AssertionError(f"slider {label!r} did not reach {value} in {max_keys} key presses (shows {now})")


def set_number(page: Page, label: str, value: float) -> None:
    """Type value into the labelled number input and leave it (Tab), as a user would."""
    control = gui_control(page, label)
    control.fill(np.format_float_positional(value, trim="-"))  # "12", "0.25", never "1e-07"
    control.press("Tab")


def set_checkbox(page: Page, label: str, checked: bool) -> None:
    """Tick or untick the labelled checkbox by clicking it (no-op when it already is)."""
    gui_control(page, label).set_checked(checked)


def select_dropdown(page: Page, label: str, option: str) -> None:
    """Open the labelled dropdown and click the option whose text is option."""
    control = gui_control(page, label)
    control.click()
    page.get_by_role("option", name=option, exact=True).click()


def gui_value(page: Page, label: str) -> Any:
    """What the labelled input shows in the page: slider thumb value, checkbox state, or input text."""
    control = gui_control(page, label)
    thumb = control.locator('[role="slider"]')
    if thumb.count():
        return _slider_state(thumb)[0]
    if control.get_attribute("type") == "checkbox":
        return control.is_checked()
    return control.input_value()
