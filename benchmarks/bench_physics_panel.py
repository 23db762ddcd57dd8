"""The workstation's physics check, server side, on one episode (issue 13 item 4).

    python benchmarks/bench_physics_panel.py [EPISODE] [--repeats 3]

EPISODE defaults to the bundled sample (generated on first use). Prints:

- check after the episode solve: from "Run physics check" to the result, the episode already solved with the
  parameters (the retargeting's tactile synthesis and metrics + the MuJoCo replay), its parts, and the same
  check again (the result kept for those parameters: shown at once);
- re-check after an edit: with "re-check after each edit" on, from new parameters to their checked result
  (the whole-episode solve, then the check);
- cancel: from Cancel to the check stopped, mid-simulation.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import threading
import time
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episode", nargs="?", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from robopaint_studio.app.studio import Studio
    from robopaint_studio.cli import bundled_sample_path

    path = (args.episode or bundled_sample_path()).resolve()
    with tempfile.TemporaryDirectory(prefix="bench_physics_") as tmp:
        folder = Path(tmp)
        shutil.copy(path, folder / path.name)
        studio = Studio(folder, proxy=False)
        try:
            studio.refresh_catalog()
            studio.open(path.name)
            assert studio.job is not None and studio.job.wait(900)
            print(f"episode: {path.name}, {studio.current.n_frames} frames, preset {studio.preset_label()}")
            params = studio.params
            for k in range(args.repeats):
                # a new value each time, so that neither the solve nor the check is one kept from before
                studio.set_params(params.replace(lambda_dir=params.lambda_dir + 1e-4 * (k + 1)), solve_episode=True)
                assert studio.job.wait(900)
                t0 = time.perf_counter()
                job = studio.start_physics_check()
                assert job.wait(900) and job.run is not None, job.error
                seconds = time.perf_counter() - t0
                check = job.run.check
                print(f"check after the solve: {seconds:.2f} s (replay {check.seconds:.2f} s), "
                      f"{'success' if check.success else 'failed'}, contact error "
                      f"{check.summary()['sim_contact_error_mean_mm']:.1f} mm")  # fmt: skip
            t0 = time.perf_counter()
            again = studio.start_physics_check()
            assert again.wait(60)
            print(f"the same check again (kept): {(time.perf_counter() - t0) * 1000:.0f} ms")

            studio.set_physics_auto(True)
            edited = params.replace(lambda_dir=params.lambda_dir + 0.01)
            t0 = time.perf_counter()
            studio.set_params(edited, solve_episode=True)
            while not (studio.physics_job is not None and studio.physics_job.params_hash == edited.hash()
                       and studio.physics_job.done):  # fmt: skip
                time.sleep(0.02)
            print(f"re-check after an edit (solve + check): {time.perf_counter() - t0:.2f} s")
            studio.set_physics_auto(False)

            stopped = threading.Event()
            asked: list[float] = []

            def on_progress(job: object) -> None:
                if getattr(job, "stage", "") == "simulate" and not asked:
                    asked.append(time.perf_counter())
                    studio.cancel_physics_check()

            studio.on("physics_progress", on_progress)
            studio.on("physics", lambda job: stopped.set())
            studio.set_params(params.replace(lambda_dir=params.lambda_dir + 0.02), solve_episode=True)
            assert studio.job.wait(900)
            studio.start_physics_check()
            assert stopped.wait(900) and asked
            print(f"cancel, mid-simulation, to stopped: {(time.perf_counter() - asked[0]) * 1000:.0f} ms")
        finally:
            studio.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
