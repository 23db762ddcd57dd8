"""The triage's per-episode record: its outcome, its numbers as floats (None where not measured)."""

from __future__ import annotations

from robopaint_studio.triage import REPORT_NUMBERS, EpisodeCheck


def test_numbers_and_outcome() -> None:
    c = EpisodeCheck(episode="a.hdf5", path="/d/a.hdf5", summary={
        "physics_success": True, "sim_contact_error_mean_mm": 3.5, "object_pos_dev_max_mm": float("nan"),
        "physics_reason": "held", "anomalies": 2})  # fmt: skip
    assert c.outcome == "checked" and c.success is True
    assert c.number("sim_contact_error_mean_mm") == 3.5 and c.number("anomalies") == 2.0
    assert c.number("object_pos_dev_max_mm") is None and c.number("physics_reason") is None
    assert c.number("physics_success") == 1.0 and c.number("missing") is None
    failed = EpisodeCheck(episode="b.hdf5", path="/d/b.hdf5", error="b.hdf5: unreadable")
    assert failed.outcome == "failed" and failed.success is None
    assert len({key for key, _, _ in REPORT_NUMBERS}) == len(REPORT_NUMBERS)
