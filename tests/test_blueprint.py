"""The episode blueprint: the views it holds, read back from a saved .rbl / the .rrd with Rerun's reader."""

from __future__ import annotations

from pathlib import Path

from rerun.chunk import RrdReader

from robopaint_studio.episode import open_episode
from robopaint_studio.logging import APPLICATION_ID, episode_blueprint, log_episode


def _view_origins(path: Path) -> set[str]:
    reader = RrdReader(path)
    origins: set[str] = set()
    for ch in reader.stream(store=reader.blueprints()[0]):
        table = ch.to_record_batch()
        for name in table.schema.names:
            if name.endswith("space_origin"):  # ViewBlueprint:space_origin
                origins |= {str(v[0]) if isinstance(v, list) else str(v) for v in table.column(name).to_pylist()}
    return origins


def test_retargeting_pane_only_when_asked(tmp_path):
    for retarget in (True, False):
        out = tmp_path / f"bp_{retarget}.rbl"
        episode_blueprint(["RGB_Camera0", "RGBD_0/color"], retarget=retarget).save(APPLICATION_ID, out)
        origins = _view_origins(out)
        assert {"world", "series/glove", "series/tactile", "world/cameras/RGB_Camera0"} <= origins
        assert ("series/retarget" in origins) == retarget


def test_a_recording_without_retargeting_has_no_empty_retargeting_pane(short_sample, tmp_path):
    out = tmp_path / "plain.rrd"
    with open_episode(short_sample) as ep:
        log_episode(ep, out, cameras=[ep.cameras[0].name], overlays=False, taxels=False)
    origins = _view_origins(out)
    assert "series/glove" in origins and "series/retarget" not in origins
