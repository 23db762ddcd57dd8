"""The workstation's review decisions: status, tags, notes and per-frame flags of the open episode (saved as
they are made), its anomalies with jump-to-frame, and the Review tab that shows them."""

from __future__ import annotations

from ..panels.review import anomaly_key, fill_review
from .episodes import EpisodeBrowsing
from .timeline import TimelineNavigation

__all__ = ["ReviewDecisions"]


class ReviewDecisions(TimelineNavigation, EpisodeBrowsing):
    """The Review tab's actions, and refreshing it (and the browser's statuses) after a review change."""

    def set_status(self, status: str) -> None:
        self.act(lambda s: s.set_status(status))

    def add_tag(self, tag: str) -> None:
        """Tag the open episode (an empty tag: nothing)."""
        if tag:
            self.act(lambda s: s.add_tag(tag))

    def remove_tag(self, tag: str) -> None:
        if tag:
            self.act(lambda s: s.remove_tag(tag))

    def set_notes(self, notes: str) -> None:
        self.act(lambda s: s.set_notes(notes))

    def clear_flag(self) -> None:
        """Clear the flag on the frame shown."""
        self.act(lambda s: s.clear_flag())

    def flag_current(self) -> None:
        """Flag the frame shown (the Review tab's frame field, which follows the timeline)."""
        label = self.review.flag_label.value.strip() or "flag"
        frame = int(self.review.flag_frame.value)
        self.act(lambda s: s.flag_frame(frame, label=label))

    def _refresh_review(self) -> None:
        ep = self.studio.current
        if ep is None:
            fill_review(self.review, None)
        else:
            fill_review(self.review, self.studio.review(), title=ep.relative, task=ep.episode.instruction)
            self._refresh_marks()
        self.refresh_episode_list()

    def goto_anomaly(self, key: str) -> None:
        """To the first frame of the anomaly chosen in the Review tab (matched against the server's options)."""
        ep = self.studio.current
        if ep is None:
            return
        for i, anomaly in enumerate(ep.anomalies):
            if anomaly_key(i, anomaly) == key and anomaly.frames:
                self.set_frame(anomaly.frames[0])
                return

