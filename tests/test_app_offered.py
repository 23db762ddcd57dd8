"""A client may choose only among the options the server offered (robopaint_studio.app.offered).

The bug, as reported: a crafted client set the Arm dropdown to ``/etc/passwd``; the server parsed it as a URDF
and sent its "link names" back. Tested the way it broke: the real ``robopaint-studio serve`` process and a
small websocket client speaking viser's protocol (tests/viser_wire.py), which sends what a page never would.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.browser import poll_until
from tests.studio_process import serving_episode
from tests.viser_wire import ViserWireClient


@pytest.fixture(scope="module")
def studio(sample: Path, tmp_path_factory: pytest.TempPathFactory):
    with serving_episode(sample, tmp_path_factory.mktemp("offered") / "episodes") as served:
        yield served.url, served.proc


def _updates(client: ViserWireClient, uuid: str) -> list[dict]:
    return [m["updates"] for m in client.messages if m.get("type") == "GuiUpdateMessage" and m.get("uuid") == uuid]


def test_a_path_sent_for_the_arm_is_refused(studio) -> None:
    url, proc = studio
    with ViserWireClient(url) as client:
        client.read(3.0)
        arm = client.gui("Arm")
        assert arm["props"]["options"] == ["ur5", "panda"] and arm["value"] == "ur5"
        seen = len(client.messages)
        client.send_value(arm["uuid"], "/etc/passwd")
        poll_until(lambda: client.read(0.3) is not None and any("refused" in line for line in proc.output),
                   timeout_s=30, what="the refusal")  # fmt: skip
        client.read(1.0)
        later = client.messages[seen:]
        text = repr(later)
        assert "root:" not in text and "/bin/" not in text, "something of /etc/passwd came back"
        assert client.gui("Arm")["value"] == "ur5"  # put back
        assert any("Arm: refused '/etc/passwd'" in line for line in proc.output)


def test_options_sent_by_a_client_are_not_shown_to_others(studio) -> None:
    """A client that sends options of its own and a value among them: no other client sees either (viser
    1.1 itself refuses an update of ``options``), and the value alone is refused by the server."""
    url, proc = studio
    with ViserWireClient(url) as client, ViserWireClient(url) as other:
        client.read(3.0)
        other.read(1.0)
        arm = client.gui("Arm")
        client.send({"type": "GuiUpdateMessage", "uuid": arm["uuid"],
                     "updates": {"options": ["ur5", "panda", "/etc/shadow"], "value": "/etc/shadow"}})  # fmt: skip
        client.send_value(arm["uuid"], "/etc/shadow")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not any("refused '/etc/shadow'" in line for line in proc.output):
            other.read(0.3)
        other.read(1.5)
        final = other.gui("Arm")
        assert final["props"]["options"] == ["ur5", "panda"] and final["value"] == "ur5", final
        assert any("Arm: refused '/etc/shadow'" in line for line in proc.output)


def test_an_offered_choice_still_works(studio) -> None:
    url, proc = studio
    with ViserWireClient(url) as client:
        client.read(3.0)
        speed = client.gui("Speed")
        client.send_value(speed["uuid"], "2x")
        client.read(1.0)
        assert not any("Speed: refused" in line for line in proc.output)
