"""Tuning: every retargeting parameter, presets, the background solve's progress and the per-frame plots."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import viser
import viser.uplot

from ...models.glove import GLOVE_PAD_NAMES
from ...retarget.params import COUPLING_MODES, RetargetParams, describe
from ...retarget.presets import list_presets
from ..offered import Choice
from .plots import set_plot_data

if TYPE_CHECKING:
    # viser 1.1.1 does not re-export the progress bar's handle type (what add_progress_bar returns)
    from viser._gui_handles import GuiProgressBarHandle

    from ..studio import PlotSeries

__all__ = [
    "LABELS",
    "SLIDERS",
    "TuningActions",
    "TuningHandles",
    "build_tuning",
    "fill_fields",
    "fill_plots",
    "params_from_fields",
]

#: slider spans (min, max, step) of the parameters a reviewer tunes by eye; the others are number fields
SLIDERS: dict[str, tuple[float, float, float]] = {
    "lambda_pos": (0.0, 5.0, 0.01),
    "lambda_dir": (0.0, 0.2, 0.001),
    "tactile_weight": (0.0, 50.0, 0.5),
    "force_k": (0.0, 50.0, 0.5),
    "force_f0": (0.0, 1.0, 0.01),
    "alpha": (0.1, 10.0, 0.1),
    "beta": (0.0, 20.0, 0.5),
    "smoothness": (0.0, 0.2, 0.001),
    "wrist_prior_pos": (0.0, 10.0, 0.01),
    "wrist_prior_rot": (0.0, 10.0, 0.01),
    "coupling": (0.0, 1.0, 0.01),
    "iterations": (1, 100, 1),
}
#: one colour per glove pad in the force plot (a qualitative palette, RGB)
PAD_COLORS = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
    (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207), (57, 59, 121), (173, 73, 74),
    (99, 121, 57), (140, 109, 49), (123, 65, 115),
)  # fmt: skip
LABELS = {
    "lambda_pos": "λ_pos",
    "lambda_dir": "λ_dir",
    "tactile_weight": "Tactile weight",
    "force_k": "Force weight k",
    "force_f0": "Force weight F0",
    "alpha": "α (1/mm)",
    "beta": "β (mm)",
    "smoothness": "Smoothness",
    "wrist_prior_pos": "Wrist prior (pos)",
    "wrist_prior_rot": "Wrist prior (rot)",
    "coupling": "Coupling weight",
    "coupling_mode": "Coupling",
    "iterations": "Iterations",
}


class TuningActions(Protocol):
    """What the Tuning tab's controls do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def on_param_edit(self, name: str) -> None: ...
    def load_preset(self, name: str) -> None: ...
    def save_preset(self, name: str) -> None: ...
    def apply_params(self, params: RetargetParams) -> None: ...


@dataclass
class TuningHandles:
    fields: dict[str, Any]
    progress: GuiProgressBarHandle
    status: viser.GuiMarkdownHandle
    preset: Choice
    load_preset: viser.GuiButtonHandle
    preset_name: viser.GuiTextHandle
    save_preset: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    plot_error: viser.GuiUplotHandle
    plot_force: viser.GuiUplotHandle


def build_tuning(gui: viser.GuiApi, ws: TuningActions) -> TuningHandles:
    defaults = RetargetParams()
    fields: dict[str, Any] = {}
    advanced: list[Any] = []
    for info in describe():
        label = LABELS.get(info.name, info.name)
        value = getattr(defaults, info.name)
        hint = f"{info.doc} [{info.unit}]" if info.unit else info.doc
        field: Choice | viser.GuiSliderHandle[float]
        if info.name == "coupling_mode":
            field = Choice(gui.add_dropdown(label, COUPLING_MODES, initial_value=value, hint=hint),
                       on_refused=ws.report_refused)
        elif info.name in SLIDERS:
            lo, hi, step = SLIDERS[info.name]
            field = gui.add_slider(label, min=lo, max=hi, step=step, initial_value=value, hint=hint)
        else:
            advanced.append(info)
            continue
        fields[info.name] = field
    with gui.add_folder("Advanced", expand_by_default=False):
        for info in advanced:
            value = getattr(defaults, info.name)
            hint = f"{info.doc} [{info.unit}]" if info.unit else info.doc
            number_step = 1 if info.type == "int" else None
            fields[info.name] = gui.add_number(info.name, initial_value=value, step=number_step, hint=hint)
    for name, handle in fields.items():
        handle.on_update(lambda _, name=name: ws.on_param_edit(name))

    progress = gui.add_progress_bar(0.0, animated=False)
    status = gui.add_markdown("")
    names = [p.name for p in list_presets()]
    first = names[0] if names else "default"
    preset = Choice(gui.add_dropdown("Preset", tuple(names) or ("default",), initial_value=first),
                    on_refused=ws.report_refused)
    load = gui.add_button("Load preset")
    preset_name = gui.add_text("Save as", initial_value="my_object")
    save = gui.add_button("Save preset")
    reset = gui.add_button("Reset to defaults")
    plot_error = _plot(gui, "Fingertip and contact error (mm)", ("tip error", "contact error", "frame"))
    plot_force = _pad_plot(gui)
    h = TuningHandles(fields, progress, status, preset, load, preset_name, save, reset, plot_error, plot_force)
    load.on_click(lambda _: ws.load_preset(preset.value))
    save.on_click(lambda _: ws.save_preset(preset_name.value.strip()))
    reset.on_click(lambda _: ws.apply_params(RetargetParams()))
    return h


def _plot(gui: viser.GuiApi, title: str, labels: tuple[str, str, str]) -> viser.GuiUplotHandle:
    x = np.arange(2, dtype=np.float64)
    series = (
        viser.uplot.Series(label="t (s)"),
        viser.uplot.Series(label=labels[0], stroke="#1f77b4", width=1.5),
        viser.uplot.Series(label=labels[1], stroke="#d62728", width=1.5),
        viser.uplot.Series(label=labels[2], stroke="#000000", width=2, points={"show": True, "size": 7}),
    )
    nan = np.full(2, np.nan)
    scales = {"x": viser.uplot.Scale(time=False)}
    return gui.add_uplot((x, nan, nan, nan), series, title=title, aspect=2.0, scales=scales)


def _pad_plot(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """Per-pad total force of the glove, one series per pad (``GLOVE_PAD_NAMES`` order), then the marker."""
    x = np.arange(2, dtype=np.float64)
    series = [viser.uplot.Series(label="t (s)")]
    for k, pad in enumerate(GLOVE_PAD_NAMES):
        r, g, b = (int(c) for c in PAD_COLORS[k % len(PAD_COLORS)])
        series.append(viser.uplot.Series(label=pad, stroke=f"rgb({r},{g},{b})", width=1.2))
    series.append(viser.uplot.Series(label="frame", stroke="#000000", width=2, points={"show": True, "size": 7}))
    nan = np.full(2, np.nan)
    scales = {"x": viser.uplot.Scale(time=False)}
    return gui.add_uplot((x, *([nan] * (len(series) - 1))), tuple(series), title="Glove pad force", aspect=1.6,
                         scales=scales)  # fmt: skip


def params_from_fields(h: TuningHandles, base: RetargetParams) -> RetargetParams:
    """The parameters the fields show (types as the dataclass declares them)."""
    values = {}
    for f in dataclasses.fields(RetargetParams):
        handle = h.fields.get(f.name)
        if handle is None:
            continue
        v = handle.value
        values[f.name] = int(round(v)) if f.type == "int" else (str(v) if f.type == "str" else float(v))
    return base.replace(**values)


def fill_fields(h: TuningHandles, params: RetargetParams) -> None:
    """Show ``params`` in the fields (slider values clipped to their span)."""
    for name, handle in h.fields.items():
        v = getattr(params, name)
        if name in SLIDERS:
            lo, hi, _ = SLIDERS[name]
            v = type(v)(min(max(v, lo), hi))
        if handle.value != v:
            handle.value = v


def fill_plots(h: TuningHandles, series: PlotSeries | None, frame: int) -> None:
    """The per-frame error and force curves with a marker at ``frame`` (first hand with data)."""
    if series is None or not len(series.time_s):
        return
    t = np.asarray(series.time_s, np.float64)
    side = next(iter(series.tip_error_mm), None)
    marker = np.full(len(t), np.nan)
    i = min(max(frame, 0), len(t) - 1)
    if side is not None:
        tip = series.tip_error_mm[side].astype(np.float64)
        contact = series.contact_error_mm[side].astype(np.float64)
        marker[i] = np.nan_to_num(tip[i])
        set_plot_data(h.plot_error, (t, tip, contact, marker))
    forces = series.pad_force.get(side or "", {})
    if forces:
        nan = np.full(len(t), np.nan)
        per_pad = [np.asarray(forces[p], np.float64) if p in forces else nan for p in GLOVE_PAD_NAMES]
        fm = np.full(len(t), np.nan)
        fm[i] = np.nanmax([f[i] for f in per_pad])
        set_plot_data(h.plot_force, (t, *per_pad, fm))
