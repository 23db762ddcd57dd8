"""Only the served address's pages may open the workstation's websocket (robopaint_studio.app.origin).

The bug, as reported: a page on http://evil.example received the full GUI state. Tested the way it broke: the
real ``robopaint-studio serve`` process, a page on another origin in a real headless Chromium, and a crafted
websocket client (tests/viser_wire.py) claiming origins.
"""

from __future__ import annotations

import http.server
import threading
from pathlib import Path

import pytest
from websockets.exceptions import InvalidStatus

from robopaint_studio.app.origin import normalise_origin, served_origins
from tests.browser import browser_page, require_browser
from tests.studio_process import serving_episode
from tests.viser_wire import ViserWireClient


def test_normalise_origin() -> None:
    assert normalise_origin("HTTP://Studio.Lab.example:8080") == "http://studio.lab.example:8080"
    assert normalise_origin("https://proxy.example:443/") == "https://proxy.example"
    assert normalise_origin("http://[::1]:8080") == "http://[::1]:8080"
    for bad in ("proxy.example", "ftp://proxy.example", "http://proxy.example/studio", "http://u@proxy.example"):
        with pytest.raises(ValueError, match="origin"):
            normalise_origin(bad)


def test_served_origins_are_the_loopback_names_on_the_port() -> None:
    origins = served_origins("127.0.0.1", 8123)
    assert {"http://localhost:8123", "http://127.0.0.1:8123", "http://[::1]:8123"} <= set(origins)
    assert not any(o.endswith(":8080") for o in origins)
    assert "http://10.1.2.3:9000" in served_origins("10.1.2.3", 9000)


@pytest.fixture(scope="module")
def studio(sample: Path, tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("origin") / "episodes"
    with serving_episode(sample, folder, "--allow-origin", "https://proxy.example") as served:
        yield served.url, served.port


def test_a_client_claiming_another_origin_is_refused(studio: tuple[str, int]) -> None:
    url, port = studio
    for origin in ("http://evil.example", f"http://evil.example:{port}", f"http://localhost:{port + 1}",
                   "https://proxy.example:8443"):  # fmt: skip
        with pytest.raises(InvalidStatus, match="403"):
            ViserWireClient(url, origin=origin)
    for origin in (f"http://localhost:{port}", f"http://127.0.0.1:{port}", "https://proxy.example", None):
        with ViserWireClient(url, origin=origin) as client:
            client.read(2.0)
            assert client.gui("Arm")["props"]["options"], f"{origin}: no GUI state"


class _EvilPage(http.server.BaseHTTPRequestHandler):
    studio_port = 0

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        body = f"""<!doctype html><title>evil</title><script>
        window.result = {{opened: false, messages: 0, closed: null}};
        const ws = new WebSocket("ws://localhost:{self.studio_port}", ["viser-v" + "{_viser_version()}"]);
        ws.onopen = () => {{ window.result.opened = true; }};
        ws.onmessage = () => {{ window.result.messages += 1; }};
        ws.onclose = (e) => {{ window.result.closed = e.code; }};
        </script>""".encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


def _viser_version() -> str:
    import viser

    return viser.__version__


@pytest.mark.slow
def test_a_page_on_another_origin_gets_nothing(studio: tuple[str, int], tmp_path: Path) -> None:
    """A real Chromium tab on http://evil.example:<port> (resolved to this machine) opens the studio's
    websocket: the handshake is refused and not one message reaches the page."""
    require_browser()
    _, port = studio
    _EvilPage.studio_port = port
    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _EvilPage)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    try:
        page_url = f"http://evil.example:{evil.server_address[1]}/"
        rules = ["--host-resolver-rules=MAP evil.example 127.0.0.1"]
        with browser_page(page_url, screenshot_dir=tmp_path, extra_args=rules) as page:
            done = "() => window.result && (window.result.closed !== null || window.result.messages > 0)"
            page.wait_for_function(done, timeout=20_000)
            result = page.evaluate("() => window.result")
            assert page.evaluate("() => location.origin") == f"http://evil.example:{evil.server_address[1]}"
    finally:
        evil.shutdown()
    assert result == {"opened": False, "messages": 0, "closed": 1006}, result
