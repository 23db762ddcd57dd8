"""Starting the workstation: ``robopaint-studio serve [EPISODE | FOLDER]``.

Binds to loopback unless told otherwise (viser alone would listen on every interface); only files under the
served folder can be opened from the browser (an episode path serves its folder and opens it); only pages of
the served address (and ``allow_origins``) may open its websocket (:mod:`.origin`).
"""

from __future__ import annotations

import getpass
import ipaddress
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .origin import allow_origins as _allow_origins
from .origin import normalise_origin, served_origins, serving_with_origins

if TYPE_CHECKING:
    import viser

    from .workstation import Workstation

__all__ = ["RunningStudio", "is_loopback", "start_studio"]


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        try:
            return all(ipaddress.ip_address(a[4][0]).is_loopback for a in socket.getaddrinfo(host, None))
        except OSError:
            return False


@dataclass
class RunningStudio:
    """A started workstation: the viser server, the workstation on it, its URL and how long the start took
    (``seconds``: until the server listened and the initial episode, if any, was opened and rendered)."""

    server: viser.ViserServer
    workstation: Workstation
    url: str
    seconds: float
    #: the ``Origin`` values whose pages may connect (``None``: clients that send none)
    origins: list[str | None]

    def stop(self) -> None:
        self.workstation.close()
        self.server.stop()


def start_studio(
    path: str | Path,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    allow_remote: bool = False,
    allow_origins: Sequence[str] = (),
    user: str | None = None,
    hand_urdf: Any = None,
    glove_urdf: Any = None,
    state_dir: str | Path | None = None,
    wait_ready: bool = True,
    timeout_s: float = 120.0,
) -> RunningStudio:
    """Serve ``path`` (an episode file: its folder, with it open; or a folder). ``allow_remote`` is required
    for a non-loopback ``host``. ``allow_origins``: origins (``scheme://host[:port]``) of other pages that may
    connect besides the served address, e.g. a reverse proxy's. ``wait_ready``: return once the initial
    episode is open and its first frame rendered (else at once). ``state_dir``: where the review store, the
    sidecars and the GUI's outputs live (:class:`~..review.state.StateDir`; default: in the folder, which is
    served read-only when it cannot be written); ``StateDirError`` (a ValueError) when it cannot be used."""
    if not is_loopback(host) and not allow_remote:
        raise PermissionError(
            f"refusing to listen on {host}: the workstation serves your data to anyone who can reach it;"
            " pass --allow-remote to do it anyway"
        )
    extra = [normalise_origin(o) for o in allow_origins]  # a bad one is refused before anything starts
    t0 = time.perf_counter()
    path = Path(path).expanduser().resolve()
    if path.is_dir():
        folder, initial = path, None
    elif path.is_file():
        folder, initial = path.parent, path.name
    else:
        raise FileNotFoundError(f"{path}: no such episode or folder")

    import viser

    from ..review.state import StateDir
    from .studio import Studio
    from .workstation import Workstation

    state = StateDir(folder, None if state_dir is None else Path(state_dir).expanduser().resolve())
    state.prepare()  # created and bound to this folder before anything is served
    studio = Studio(folder, user=user or getpass.getuser(), hand_urdf=hand_urdf, glove_urdf=glove_urdf,
                    state=state)  # fmt: skip
    origins: list[str | None] = []
    with serving_with_origins(origins):
        server = viser.ViserServer(host=host, port=port, label="robopaint studio", verbose=False)
    origins += served_origins(host, server.get_port())
    _allow_origins(origins, extra)
    try:
        ws = Workstation(server, studio, initial=None)
        if initial is not None:
            opened = ws.open_episode_async(initial)
            if wait_ready:
                opened.join(timeout_s)
                ws.flush(timeout_s)
    except BaseException:
        server.stop()
        studio.close()
        raise
    url = f"http://{'localhost' if is_loopback(host) else host}:{server.get_port()}"
    return RunningStudio(server, ws, url, time.perf_counter() - t0, origins)
