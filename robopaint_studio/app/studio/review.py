"""The studio's review actions on the open episode (status, tags, notes, flags, saved in the review store) and
the frames worth a look next."""

from __future__ import annotations

from typing import cast

import numpy as np

from ...physics import failure_frames
from ...render.occlusion import flag_frames
from ...review.records import Status
from ...review.store import EpisodeReview
from ..marks import TimelineMarks
from .core import StudioCore

__all__ = ["StudioReview"]


class StudioReview(StudioCore):
    """Deciding on the open episode and finding the frames to look at next (each change emits ``review``)."""

    def review(self) -> EpisodeReview:
        return self.store.get(self._require().relative)

    def _reviewed(self) -> EpisodeReview:
        review = self.review()
        self._emit("review", review)
        return review

    def set_status(self, status: str) -> EpisodeReview:
        """Decide on the open episode; the decision keeps the current parameters (values, hash, preset)."""
        params = self.params
        # the store checks ``status`` (a ValueError naming the statuses): a page's string is passed as it came
        self.store.set_status(self._require().relative, cast(Status, status), user=self.user,
                              params_hash=params.hash(), params=params.to_dict(),
                              preset=self.preset_label())  # fmt: skip
        return self._reviewed()

    def add_tag(self, tag: str) -> EpisodeReview:
        self.store.add_tag(self._require().relative, tag, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def remove_tag(self, tag: str) -> EpisodeReview:
        self.store.remove_tag(self._require().relative, tag, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def set_notes(self, notes: str) -> EpisodeReview:
        self.store.set_notes(self._require().relative, notes, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def flag_frame(self, frame: int | None = None, *, label: str = "flag", note: str = "") -> EpisodeReview:
        i = self.frame if frame is None else int(frame)
        self.store.set_flag(self._require().relative, i, label=label, note=note, user=self.user,
                            params_hash=self.params.hash())  # fmt: skip
        return self._reviewed()

    def clear_flag(self, frame: int | None = None) -> EpisodeReview:
        i = self.frame if frame is None else int(frame)
        self.store.clear_flag(self._require().relative, i, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def timeline_marks(self) -> TimelineMarks:
        """The frames worth a look: flags, anomaly frames, out-of-reach and arm-occluded frames, where the
        physics check shown fails (:func:`~robopaint_studio.physics.failure_frames`), and the quality flags the
        folder check (``robopaint-studio check``) stored for the episode."""
        ep = self._require()
        robot, occlusion, run = self.robot, self.occlusion, self.physics_run
        n = ep.n_frames
        quality = self.store.check_flags(ep.relative)
        physics = () if run is None or run.relative != ep.relative else np.unique(np.concatenate(
            list(failure_frames(run.check, run.physics).values()))).tolist()  # fmt: skip
        return TimelineMarks.of(
            flag=(f.frame for f in self.review().flags),
            anomaly=(f for a in ep.anomalies for f in a.frames if 0 <= f < n),
            unreachable=() if robot is None else np.flatnonzero(~robot.arm.reachable).tolist(),
            occluded=() if occlusion is None else flag_frames(occlusion, self.occlusion_threshold).tolist(),
            physics=(f for f in physics if 0 <= f < n),
            quality=(f for q in quality for f in range(q.frame, q.end_frame + 1) if 0 <= f < n),
        )

    def next_flagged(self, frame: int | None = None) -> int | None:
        """The first flagged frame after ``frame`` (default: the current one), wrapping around; None: none."""
        flags = sorted(f.frame for f in self.review().flags)
        if not flags:
            return None
        i = self.frame if frame is None else int(frame)
        later = [f for f in flags if f > i]
        return later[0] if later else flags[0]
