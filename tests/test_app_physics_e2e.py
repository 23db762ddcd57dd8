"""End to end: the Physics tab of the workstation (robopaint_studio.app.workstation.physics) in a real headless
Chromium on the sample: "Run physics check" clicked in the page runs the check on the server, the page shows its
verdict and contact error, the ghost stands where the simulation has the object, the failure frames are on the
timeline (and reached with "Next failure frame"), a parameter edit marks the result stale, the ghost can be hidden,
and the Episodes list shows the check's numbers. Screenshots go to ``screenshots/`` under the test's tmp path."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.app.panels.timeline import shown_slider_marks
from tests.browser import (
    browser_page,
    click_button,
    free_port,
    poll_until,
    require_browser,
    screenshot_not_blank,
    set_checkbox,
    wait_for_viser_scene,
)

pytestmark = pytest.mark.slow


def test_the_physics_check_from_the_page(sample: Path, tmp_path: Path) -> None:
    require_browser()
    from robopaint_studio.app.server import start_studio

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    shots = tmp_path / "screenshots"
    print(f"\nscreenshots: {shots}")
    running = start_studio(folder / sample.name, port=free_port(), user="e2e")
    ws, studio = running.workstation, running.workstation.studio
    try:
        with browser_page(running.url, screenshot_dir=shots, viewport=(1600, 1000)) as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode/physics_ghost"])
            page.get_by_role("tab", name="Physics").click()
            click_button(page, "Run physics check")
            verdict = page.get_by_text(re.compile(r"^(Success: the grasp holds\.|Failed:)"))
            verdict.first.wait_for(timeout=300_000)
            run = studio.physics_run
            assert run is not None and run.relative == studio.current.relative
            said = verdict.first.inner_text()
            assert said.startswith("Success") == run.check.success
            # the contact error the page shows is the check's
            mean = run.check.summary()["sim_contact_error_mean_mm"]
            row = page.get_by_role("row").filter(has_text="contact error (mean)")
            cell = row.get_by_role("cell").nth(1).inner_text()
            assert re.fullmatch(r"\d+\.\d mm", cell) and float(cell.split()[0]) == pytest.approx(mean, abs=0.051)
            assert run.params_hash in page.locator("code").filter(has_text=run.params_hash).first.inner_text()
            screenshot_not_blank(page, shots / "physics.png")

            # the ghost is where the simulation has the object at the frame shown, and follows the timeline
            ws.set_frame(100)
            assert ws.flush(30)
            assert ws.ghost is not None and ws.ghost.shown is not None
            name, pose = ws.ghost.shown
            assert name == run.check.object_name
            np.testing.assert_allclose(pose, run.check.T_world_obj_sim[100])
            handle = ws.ghost.meshes[name]
            np.testing.assert_allclose(handle.position, run.check.T_world_obj_sim[100][:3, 3], atol=1e-6)
            # the failure frames are marked P on the slider the page shows
            physics_marks = studio.timeline_marks().frames.get("physics", ())
            labels = "".join(label for _, label in shown_slider_marks(ws.timeline.frame))
            assert ("P" in labels) == bool(physics_marks)
            poll_until(lambda: np.isfinite(ws.physics_plot.data[1]).sum() > 10, timeout_s=10,
                       what="the deviation curve on the timeline")  # fmt: skip
            page.get_by_role("tab", name="Timeline").click()
            page.wait_for_timeout(300)
            screenshot_not_blank(page, shots / "timeline.png")

            # a parameter edit: the result shown is for the old parameters, and the page says so at once
            page.get_by_role("tab", name="Physics").click()
            ws.tuning.fields["lambda_dir"].value = float(studio.params.lambda_dir) + 0.01
            page.get_by_text(re.compile(r"^Stale:")).first.wait_for(timeout=20_000)
            assert studio.physics_stale() and studio.physics_run is run

            # the ghost's toggle and the failure frames' next button, in the page
            set_checkbox(page, "Show simulated object", False)
            poll_until(lambda: ws.ghost is not None and not ws.ghost.visible, timeout_s=10, what="the ghost hidden")
            if physics_marks:
                at = studio.frame
                click_button(page, "Next failure frame")
                expected = studio.timeline_marks().step(at, +1, kinds=["physics"])
                poll_until(lambda: studio.frame == expected, timeout_s=10, what="the next failure frame")
            # the Episodes list has the check's line, with its key
            page.get_by_role("tab", name="Episodes").click()
            sign = "✓" if run.check.success else "✗"
            page.get_by_text(re.compile(rf"sim {sign} · ce {mean:.1f} · dev \d+")).first.wait_for(timeout=20_000)
            page.get_by_text(re.compile(r"contact error in the simulation")).first.wait_for(timeout=5_000)
            screenshot_not_blank(page, shots / "episodes.png")
    finally:
        running.stop()
    assert ws.errors == []
