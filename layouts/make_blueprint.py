"""Write ``layouts/episode.rbl``: the Rerun blueprint of an episode log (camera grid, 3D scene, time series).

Usage: ``python layouts/make_blueprint.py [OUT.rbl]``. The layout is built by
:func:`robopaint_studio.logging.episode_blueprint` for the DF-2 rig's cameras (11 RGB + 3 RGB-D colour
streams); :func:`robopaint_studio.logging.log_episode` sends the same blueprint, built for the episode's own
cameras, into every recording.
"""

from __future__ import annotations

import sys
from pathlib import Path

from robopaint_studio.logging.blueprint import APPLICATION_ID, DEFAULT_RIG_CAMERAS, LAYOUT_RBL, episode_blueprint


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else LAYOUT_RBL
    episode_blueprint(DEFAULT_RIG_CAMERAS).save(APPLICATION_ID, out)
    print(f"wrote {out} ({out.stat().st_size} bytes, {len(DEFAULT_RIG_CAMERAS)} camera views)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
