"""Physics: run the physics check of the open episode (progress, cancel), re-check after each edit, the
simulated object as a ghost in 3D, previous / next failure frame, and what the check found (success or why
not, and its numbers) for which parameters, marked stale once they changed; the per-frame plot of deviation
and contact error for the timeline (:func:`build_physics_plot`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import viser
import viser.uplot

from ..marks import MARK_KINDS
from ..text import md_code, md_text
from .plots import set_plot_data

if TYPE_CHECKING:
    # viser 1.1.1 does not re-export the progress bar's handle type (what add_progress_bar returns)
    from viser._gui_handles import GuiProgressBarHandle

    from ..studio import PhysicsJob, PhysicsRun

__all__ = [
    "PhysicsActions",
    "PhysicsHandles",
    "build_physics",
    "build_physics_plot",
    "clear_physics_plot",
    "fill_physics_job",
    "fill_physics_plot",
    "fill_physics_result",
    "physics_result_markdown",
]

NOT_CHECKED = "Not checked yet: **Run physics check** replays the retargeted hand with the object in MuJoCo."


class PhysicsActions(Protocol):
    """What the Physics tab's controls do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def run_physics_check(self) -> None: ...
    def cancel_physics_check(self) -> None: ...
    def set_physics_auto(self, on: bool) -> None: ...
    def show_physics_ghost(self, on: bool) -> None: ...
    def jump_physics_mark(self, direction: int) -> None: ...


@dataclass
class PhysicsHandles:
    run: viser.GuiButtonHandle
    cancel: viser.GuiButtonHandle
    auto: viser.GuiCheckboxHandle
    ghost: viser.GuiCheckboxHandle
    previous_failure: viser.GuiButtonHandle
    next_failure: viser.GuiButtonHandle
    progress: GuiProgressBarHandle
    #: what the check is doing, or why it stopped
    status: viser.GuiMarkdownHandle
    #: what the check shown found, for which parameters (stale or not)
    result: viser.GuiMarkdownHandle


def build_physics(gui: viser.GuiApi, ws: PhysicsActions) -> PhysicsHandles:
    run = gui.add_button("Run physics check", hint="Replay the retargeted DexH13 with the object in MuJoCo")
    cancel = gui.add_button("Cancel check", disabled=True)
    auto = gui.add_checkbox("Re-check after each edit", initial_value=False,
                            hint="Run the check again whenever new parameters have solved the episode")  # fmt: skip
    ghost = gui.add_checkbox("Show simulated object", initial_value=True,
                             hint="The object where the simulation has it, beside the recorded one")  # fmt: skip
    previous_failure = gui.add_button("Previous failure frame", hint="The previous frame marked P on the timeline")
    next_failure = gui.add_button("Next failure frame", hint="The next frame marked P on the timeline")
    progress = gui.add_progress_bar(0.0, animated=False)
    status = gui.add_markdown("")
    result = gui.add_markdown(NOT_CHECKED)
    h = PhysicsHandles(run, cancel, auto, ghost, previous_failure, next_failure, progress, status, result)
    run.on_click(lambda _: ws.run_physics_check())
    cancel.on_click(lambda _: ws.cancel_physics_check())
    auto.on_update(lambda _: ws.set_physics_auto(bool(auto.value)))
    ghost.on_update(lambda _: ws.show_physics_ghost(bool(ghost.value)))
    previous_failure.on_click(lambda _: ws.jump_physics_mark(-1))
    next_failure.on_click(lambda _: ws.jump_physics_mark(+1))
    return h


def _number(value: object, form: str, missing: str) -> str:
    """``value`` formatted, or ``missing`` when it is not a finite number (NaN: nothing was measured)."""
    return form.format(value) if isinstance(value, float | int) and math.isfinite(value) else missing


def _mm(value: object, digits: int = 1) -> str:
    return _number(value, f"{{:.{digits}f}} mm", "not measured")


def physics_result_markdown(run: PhysicsRun, *, params_hash: str, physics_hash: str,
                            failures: dict[str, np.ndarray]) -> str:  # fmt: skip
    """What ``run`` found, for which parameters; "stale" when ``params_hash`` / ``physics_hash`` (the current
    ones) differ from the run's; ``failures``: its marked frames by why
    (``robopaint_studio.physics.failure_frames``)."""
    check, s = run.check, run.check.summary()
    obj = md_text(check.object_name)
    if check.success:
        verdict = f"**Success: the grasp holds.** The simulated {obj} follows the recording ({md_text(check.side)}"
        verdict += " hand)."
    else:
        verdict = f"**Failed:** {md_text(check.reason or 'the success rule is not met')}."
    drop = s["physics_drop_frame"]
    rows = (
        ("contact error (mean)", _mm(s["sim_contact_error_mean_mm"])),
        ("object deviation max / final",
         f"{_mm(s['object_pos_dev_max_mm'], 0)} / {_mm(s['object_final_pos_dev_mm'], 0)}"),
        ("object rotation max", _number(s["object_rot_dev_max_deg"], "{:.0f} deg", "not measured")),
        ("penetration max", _mm(s["sim_penetration_max_mm"])),
        ("pads touching as the glove says", _number(s["pad_contact_agreement"], "{:.0%}", "no glove contact")),
        ("drop frame", "none" if drop == -1 else str(drop)),
    )  # fmt: skip
    p = run.physics
    rule = (f"Success means: within {p.follow_pos_mm:.0f} mm and {p.follow_rot_deg:.0f} deg of the recording while"
            f" it is manipulated (95th percentile), within {p.final_pos_mm:.0f} mm at the end, never dropped (over"
            f" {p.drop_pos_mm:.0f} mm off with no hand contact).")  # fmt: skip
    lines = [verdict, "", "| measure | value |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows), "", rule, ""]
    marked = [f"drop at frame {int(failures['drop'][0])}"] if len(failures.get("drop", ())) else []
    for kind, what in (("deviation", f"over {run.physics.follow_pos_mm:.0f} mm off"),
                       ("rotation", f"over {run.physics.follow_rot_deg:.0f} deg off"),
                       ("penetration", "with a penetration spike")):  # fmt: skip
        if len(failures.get(kind, ())):
            marked.append(f"{len(failures[kind])} frames {what}")
    letter = MARK_KINDS["physics"][0]
    lines.append(f"Marked {letter} on the timeline: {'; '.join(marked)}." if marked else "No frame marked.")
    lines.append("")
    lines.append(f"Parameters {md_code(run.params_hash)} ({md_text(run.preset)}), physics {md_code(run.physics_hash)}"
                 f" ({md_text(run.physics_source)}); checked in {run.seconds:.1f} s.")  # fmt: skip
    if run.params_hash != params_hash or run.physics_hash != physics_hash:
        lines.append("")
        lines.append("**Stale:** the parameters changed since this check. Run it again, or turn on re-check after"
                     " each edit.")
    lines.extend(f"- {md_text(note)}" for note in check.notes)
    return "\n".join(lines)


def fill_physics_result(h: PhysicsHandles, run: PhysicsRun | None, *, params_hash: str, physics_hash: str,
                        failures: dict[str, np.ndarray]) -> None:  # fmt: skip
    """The result shown (sent to the page only when its text changed: this runs on every parameter edit)."""
    text = NOT_CHECKED if run is None else physics_result_markdown(
        run, params_hash=params_hash, physics_hash=physics_hash, failures=failures)  # fmt: skip
    if h.result.content != text:
        h.result.content = text


def fill_physics_job(h: PhysicsHandles, job: PhysicsJob | None) -> None:
    """The progress bar, the status line and which buttons apply, for the check under way or last run."""
    running = job is not None and not job.done
    h.cancel.disabled = not running
    # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
    h.progress.value = 100.0 * (job.fraction() if job is not None else 0.0)  # type: ignore[misc]
    if job is None:
        h.status.content = ""
    elif running:
        h.status.content = f"Checking: {job.describe()} ..."
    elif job.cancelled:
        h.status.content = "Check cancelled."
    elif job.error is not None:
        h.status.content = f"**Check failed to run:** {md_text(f'{type(job.error).__name__}: {job.error}')}"
    else:
        h.status.content = ""


# -- the plot on the timeline -------------------------------------------------------------------------------
def build_physics_plot(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """Object deviation and contact error (mm) per frame, the follow tolerance, and the frame shown."""
    x = np.arange(2, dtype=np.float64)
    series = (
        viser.uplot.Series(label="frame"),
        viser.uplot.Series(label="object deviation", stroke="#1f77b4", width=1.5),
        viser.uplot.Series(label="contact error", stroke="#d62728", width=1.5),
        viser.uplot.Series(label="tolerance", stroke="#7f7f7f", width=1.0, dash=(6.0, 4.0)),
        viser.uplot.Series(label="shown", stroke="#000000", width=2, points={"show": True, "size": 7}),
    )
    nan = np.full(2, np.nan)
    scales = {"x": viser.uplot.Scale(time=False)}
    return gui.add_uplot((x, nan, nan, nan, nan), series, title="Physics check (mm)", aspect=2.0, scales=scales)


def clear_physics_plot(plot: viser.GuiUplotHandle) -> None:
    """No curves (a new episode, not checked yet)."""
    nan = np.full(2, np.nan)
    plot.data = (np.arange(2, dtype=np.float64), nan, nan, nan, nan)


def fill_physics_plot(plot: viser.GuiUplotHandle, run: PhysicsRun | None, frame: int) -> None:
    """The check's per-frame curves with a marker at ``frame`` (no check: the plot is left as it is)."""
    if run is None or not len(run.check.object_pos_dev_mm):
        return
    check = run.check
    n = len(check.object_pos_dev_mm)
    x = np.arange(n, dtype=np.float64)
    deviation = np.asarray(check.object_pos_dev_mm, np.float64)
    contact = np.asarray(check.contact_error_mm, np.float64)
    tolerance = np.full(n, float(run.physics.follow_pos_mm))
    marker = np.full(n, np.nan)
    i = min(max(int(frame), 0), n - 1)
    marker[i] = float(np.nan_to_num(deviation[i]))
    set_plot_data(plot, (x, deviation, contact, tolerance, marker))
