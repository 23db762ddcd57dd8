"""Which web pages may drive the workstation: the websocket accepts only the served address's ``Origin``.

A browser lets any page open a websocket to any address and sends that page's origin with it; without a check,
a page on ``http://evil.example`` that a reviewer happens to open could read the whole GUI state and press
its buttons. viser (1.1) has no option for this, but the websockets library it serves with checks ``Origin``
against a list it is given (``serve(origins=...)``): :func:`serving_with_origins` hands viser's server that
list while it starts. The list is filled once the port is known (viser may move to the next free port) and
read again by every handshake, so :func:`allow_origins` can extend it later.

Clients that send no ``Origin`` (scripts, not browsers) are accepted: the check defends against pages, and a
program that can reach the port can claim any origin anyway.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterable, Iterator, MutableSequence
from typing import Any
from urllib.parse import urlsplit

__all__ = ["allow_origins", "normalise_origin", "served_origins", "serving_with_origins"]


def normalise_origin(origin: str) -> str:
    """``scheme://host[:port]`` as a browser sends it (lower case, no path, no default port); raises
    ``ValueError`` for anything else."""
    parts = urlsplit(origin.strip())
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ValueError(f"{origin!r}: an origin is scheme://host[:port], e.g. http://studio.lab.example:8080")
    if parts.path not in ("", "/") or parts.query or parts.fragment or parts.username:
        raise ValueError(f"{origin!r}: an origin has no path, query or user, only scheme://host[:port]")
    host = parts.hostname.lower()
    host = f"[{host}]" if ":" in host else host
    default = {"http": 80, "https": 443}[parts.scheme]
    port = "" if parts.port in (None, default) else f":{parts.port}"
    return f"{parts.scheme}://{host}{port}"


def _host_names(host: str) -> set[str]:
    """The names a browser may use for ``host`` (the address the server listens on)."""
    names = {"localhost", "127.0.0.1", "::1"}
    if host not in ("", "0.0.0.0", "::"):
        names.add(host)
    else:  # every interface: this machine's names and addresses
        with contextlib.suppress(OSError):
            names.update({socket.gethostname(), socket.getfqdn()})
            for info in socket.getaddrinfo(socket.gethostname(), None):
                names.add(str(info[4][0]))
    return {n.lower() for n in names if n}


def served_origins(host: str, port: int) -> list[str]:
    """The origins of the pages this server serves itself on ``host``:``port`` (http and https: behind a TLS
    proxy on the same port the page is https)."""
    out = []
    for name in sorted(_host_names(host)):
        literal = f"[{name}]" if ":" in name else name
        out += [f"http://{literal}:{port}", f"https://{literal}:{port}"]
    return out


def allow_origins(origins: MutableSequence[Any], extra: Iterable[str]) -> None:
    """Accept pages from ``extra`` too (e.g. a reverse proxy's public address)."""
    for origin in extra:
        o = normalise_origin(origin)
        if o not in origins:
            origins.append(o)


@contextlib.contextmanager
def serving_with_origins(origins: MutableSequence[Any]) -> Iterator[None]:
    """While the block runs (start viser's server in it), websockets servers are created with ``origins``:
    the handshake of a page from any other origin is answered 403. ``None`` in the list accepts clients that
    send no ``Origin``; it is added here."""
    import websockets.asyncio.server as ws_server

    if None not in origins:
        origins.append(None)
    original = ws_server.serve

    class _Serve(original):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            kwargs.setdefault("origins", origins)
            super().__init__(*args, **kwargs)

    ws_server.serve = _Serve  # type: ignore[misc]
    try:
        yield
    finally:
        ws_server.serve = original  # type: ignore[misc]
