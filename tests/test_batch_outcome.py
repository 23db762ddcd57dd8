"""An episode's outcome as JSON and back: every field kept, its check summarised (the review store holds it)."""

from __future__ import annotations

import json

from robopaint_studio.batch import DONE, FAILED, EpisodeOutcome
from robopaint_studio.triage import EpisodeCheck


def test_an_outcome_round_trips_through_json() -> None:
    outcome = EpisodeOutcome(episode="sub/a.hdf5", status=DONE, seconds=3.25, wall_seconds=3.5, frames=45,
                             attempts=2, export="exported", shard="sub--a-0123", warnings=["w"],
                             worker_peak_rss_mb=512.0, node="n1",
                             check=EpisodeCheck(episode="sub/a.hdf5", path="/d/a.hdf5", preset="bottle"))  # fmt: skip
    data = json.loads(json.dumps(outcome.to_json()))
    assert data["check"] == {"error": None, "flags": 0, "preset": "bottle"}
    back = EpisodeOutcome.from_json(data)
    assert back.ok and back.check is None
    assert {k: v for k, v in vars(back).items() if k != "check"} == {
        k: v for k, v in vars(outcome).items() if k != "check"
    }
    assert not EpisodeOutcome(episode="b", status=FAILED, error="x").ok
