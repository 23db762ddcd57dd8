"""The workstation's episodes: opening one (in a worker thread, with a notification), the folder's listing
(scanned in the background), the next unreviewed episode, and the Rerun recording of the open one."""

from __future__ import annotations

import threading
from pathlib import Path

import viser

from ..panels.episodes import fill_details, fill_episodes, selected_status
from .core import WorkstationCore

__all__ = ["EpisodeBrowsing"]


class EpisodeBrowsing(WorkstationCore):
    """The Episodes tab's actions (the export's are in :mod:`.export`)."""

    def _init_episodes(self) -> None:
        self._opening = threading.Lock()
        #: the last Rerun recording written from the GUI
        self.last_rerun: Path | None = None
        #: set once the folder listing is in the episode browser (it is scanned in the background)
        self.catalog_ready = threading.Event()

    def open_episode_async(self, relative: str, *, client: viser.ClientHandle | None = None) -> threading.Thread:
        """Open an episode in a worker thread with a loading notification (on ``client``, or every client)."""
        notes = [c.add_notification("Opening episode", relative, loading=True, with_close_button=False)
                 for c in self._clients(client)]  # fmt: skip

        def work() -> None:
            with self._opening:
                try:
                    self.studio.open(relative)
                except Exception as exc:  # noqa: BLE001 - shown to the user, the server keeps running
                    self._report(exc)
                    for n in notes:
                        n.title, n.body, n.loading, n.with_close_button = "Could not open", str(exc), False, True
                        n.color = "red"
                    return
                for n in notes:
                    n.remove()

        t = threading.Thread(target=work, name="open-episode", daemon=True)
        t.start()
        return t

    def write_rerun_async(self, *, client: viser.ClientHandle | None = None) -> threading.Thread:
        """Write the open episode's Rerun recording in a worker thread, with a progress notification."""
        notes = [c.add_notification("Writing Rerun recording", "", loading=True, with_close_button=False)
                 for c in self._clients(client)]  # fmt: skip

        def work() -> None:
            try:
                path = self.studio.write_rerun()
            except Exception as exc:  # noqa: BLE001 - shown to the user, the server keeps running
                self._report(exc)
                for n in notes:
                    n.remove()
                return
            self.last_rerun = path
            for n in notes:
                n.title, n.body, n.loading, n.with_close_button = "Rerun recording written", str(path), False, True

        t = threading.Thread(target=work, name="rerun-log", daemon=True)
        t.start()
        return t

    def _scan_catalog(self) -> None:
        try:
            self.studio.refresh_catalog()
        except Exception as exc:  # noqa: BLE001 - an unreadable folder is reported, the server keeps running
            self._report(exc)
        finally:
            self.catalog_ready.set()

    def rescan(self) -> None:
        self.studio.refresh_catalog()

    def refresh_episode_list(self) -> None:
        """The episode browser's list and table from the store and the catalog (its status filter applied)."""
        rows = self.studio.episodes(status=selected_status(self.episodes))
        current = self.studio.current.relative if self.studio.current is not None else None
        fill_episodes(self.episodes, rows, current=current, entries=self.studio.entries,
                      physics=self.studio.physics_rows())  # fmt: skip

    def show_episode_details(self) -> None:
        """Under the table: why the selected file cannot be read (nothing when it can)."""
        fill_details(self.episodes, self.studio.entries)

    def open_next_unreviewed(self, *, client: viser.ClientHandle | None = None) -> threading.Thread | None:
        """Open the next unreviewed episode of the folder (a reviewer goes through it with the keyboard)."""
        nxt = self.studio.next_unreviewed()
        if nxt is None:
            for c in self._clients(client):
                c.add_notification("Review", "No unreviewed episode left in this folder.", auto_close_seconds=5.0)
            return None
        return self.open_episode_async(nxt, client=client)

