"""A small websocket client speaking viser's wire protocol, for tests that act as a hostile client would.

A browser page is not needed to drive a viser server: any program can open its websocket (subprotocol
``viser-v<version>``), read the GUI state it broadcasts and send ``GuiUpdateMessage``s with any value. The
server's frames are ``[u64 decompressed size][u64 compressed size][zstd msgpack][padding][binary buffers]``
(viser/infra/_infra.py ``_message_producer``); the client's messages are plain msgpack dicts with a ``type``.
"""

from __future__ import annotations

import time
from typing import Any

import msgspec.msgpack
import viser
import zstandard
from websockets.sync.client import ClientConnection, connect

__all__ = ["ViserWireClient", "decode_frame"]


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server frame (binary buffers left out: only their placeholders remain)."""
    compressed_size = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + compressed_size])
    return list(msgspec.msgpack.decode(inner)["messages"])


class ViserWireClient:
    """Connect to ``url`` (``http://host:port``) sending ``origin`` as the ``Origin`` header (None: none).
    Raises websockets' ``InvalidStatus`` when the server refuses the handshake."""

    def __init__(self, url: str, *, origin: str | None = None, open_timeout: float = 10.0) -> None:
        ws_url = url.replace("http://", "ws://", 1).replace("https://", "wss://", 1)
        headers = {"Origin": origin} if origin is not None else None
        self.connection: ClientConnection = connect(
            ws_url,
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            additional_headers=headers,
            open_timeout=open_timeout,
            max_size=None,
        )
        #: every message received so far, in order
        self.messages: list[dict[str, Any]] = []
        # viser counts a client as connected (its inputs' callbacks run) from its first camera report
        self.send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, 0.0, 1.0),
                   "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
                   "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)})  # fmt: skip

    def read(self, seconds: float) -> list[dict[str, Any]]:
        """Receive for ``seconds``; returns the messages that came in."""
        out: list[dict[str, Any]] = []
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.connection.recv(timeout=left)
            except TimeoutError:
                break
            if isinstance(frame, bytes):
                out += decode_frame(frame)
        self.messages += out
        return out

    def gui(self, label: str) -> dict[str, Any]:
        """The latest creation message of the GUI element labelled ``label`` (with later updates applied to
        its ``props`` / ``value``)."""
        found: dict[str, Any] | None = None
        for m in self.messages:
            props = m.get("props")
            if isinstance(props, dict) and props.get("label") == label and "uuid" in m:
                found = {**m, "props": dict(props)}
            elif found is not None and m.get("type") == "GuiUpdateMessage" and m.get("uuid") == found["uuid"]:
                for key, value in m["updates"].items():
                    if key == "value":
                        found["value"] = value
                    else:
                        found["props"][key] = value
        if found is None:
            raise KeyError(f"no GUI element labelled {label!r} among {len(self.messages)} messages")
        return found

    def send(self, message: dict[str, Any]) -> None:
        """Send any message (a dict with its ``type``), as a page or anything else could."""
        self.connection.send(msgspec.msgpack.encode(message))

    def send_value(self, uuid: str, value: Any) -> None:
        """Set a GUI input's value, as a page would when the person changes it."""
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, uuid: str) -> None:
        """Press a button (viser's client sends its value as True)."""
        self.send_value(uuid, True)

    def close(self) -> None:
        self.connection.close()

    def __enter__(self) -> ViserWireClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
