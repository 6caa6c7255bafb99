"""The Bokeh document of the tuning page: knobs on the left, traces, claims and Bode view on the right.

``Page(doc, config)`` builds one visitor's page into ``doc``. A change of a knob is parsed and
checked (``cosim.app.knobs``); a refused value puts its message on the page and changes nothing
else. An accepted one goes to the page's ``Runner``, whose result comes back on the document's
own thread (``doc.add_next_tick_callback``) and replaces the plotted data and the claims; a run
that fails (refused step, FMU error) shows its message, the last good result stays, and the knobs
go back to the values that made it.

Names of the models a browser can look up (``Bokeh.documents[0].get_model_by_name``): "series"
(the traces of the shown run), "claims" (a Div; each claim's mark is "PASS" or "FAIL"), "status",
"command", "bode_curves", "bode_points", and "knob:<name>" / "field:<name>" for each knob's
slider (or select) and field.
"""
from __future__ import annotations

import html
import threading
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import (Button, ColumnDataSource, Div, RadioButtonGroup, Select, Slider, TabPanel, Tabs,
                          TextInput)
from bokeh.plotting import figure

from cosim.paper.experiments import EXPERIMENTS, scheduled_operating_points

from . import knobs as K
from .runner import Failure, Request, RunOutput, Runner, is_bode

#: Most points of a trace sent to the browser (longer runs are thinned evenly).
MAX_POINTS = 3000
POLE_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")
MODE_COLOURS = {0: "#1f77b4", 1: "#d62728", 2: "#2ca02c"}
AS_EXPERIMENT = "as the experiment has it"


@dataclass
class AppConfig:
    """What every page of a server shares.

    Attributes
    ----------
    fmu_dir : Path
        The FMUs (``build/fmus/native``).
    out_dir : Path
        Where "save" writes (a sub-folder per save).
    experiment : str
        The experiment a new page opens with.
    limit : threading.Semaphore
        The simulations running at once, across pages.
    knobs : dict
        ``cosim.app.knobs.knobs_for(fmu_dir)``, read once.
    """

    fmu_dir: Path
    out_dir: Path
    experiment: str = "fig11"
    limit: threading.Semaphore = field(default_factory=lambda: threading.Semaphore(1))
    knobs: dict = field(default_factory=dict)


class PageLimit:
    """Counts a server's open pages and refuses one past ``most`` (each page holds a thread, a
    set of FMU instances and its last result)."""

    def __init__(self, most: int):
        self.most, self.open = int(most), 0
        self._lock = threading.Lock()

    def take(self) -> bool:
        with self._lock:
            if self.open >= self.most:
                return False
            self.open += 1
            return True

    def give(self) -> None:
        with self._lock:
            self.open -= 1


def make_page(doc, config: AppConfig, pages: PageLimit, schedule=None):
    """The page for a new session in ``doc``: a ``Page``, or a note when ``pages`` are all open."""
    if not pages.take():
        doc.add_root(Div(text=f"<b>The tuning page is open {pages.most} times already</b>, as many as this "
                              "server serves. Close one and load this page again.", name="full"))
        return None
    doc.on_session_destroyed(lambda ctx: pages.give())
    return Page(doc, config)


def series_of(res) -> dict:
    """The columns the plots draw from one run (mm for gaps, SI otherwise), thinned to MAX_POINTS,
    in single precision."""
    d = res.data
    names = d.dtype.names
    step = max(1, int(np.ceil(len(d) / MAX_POINTS)))
    pick = slice(None, None, step)
    out = {"t": np.asarray(d["time"][pick])}
    for k in range(1, 5):
        out[f"gap{k}"] = 1e3 * d[f"plant.gap{k}"][pick]
        out[f"i{k}"] = d[f"plant.i{k}"][pick]
        out[f"e{k}"] = d[f"controller.e{k}"][pick]
    out["z_ref"] = 1e3 * (d["controller.z_ref"][pick] if "controller.z_ref" in names else
                          np.full(len(out["t"]), np.nan))
    out["Fd_hat"] = d["controller.Fd_hat"][pick]
    out["F_applied"] = d["disturbance.F_z"][pick] + 9.81 * d["disturbance.m_load"][pick]
    if "controller.g_op" in names and "controller.i_op" in names:     # an output carries the cell
        g_op, i_op = d["controller.g_op"], d["controller.i_op"]
    else:                                                             # the controller's rule, replayed
        g_op, i_op = scheduled_operating_points(res)
    out["g_op"], out["i_op"] = 1e3 * np.asarray(g_op)[pick], np.asarray(i_op)[pick]
    # single precision to the browser: half the bytes, seven digits are more than a plot shows
    return {k: np.asarray(v, dtype=np.float32) for k, v in out.items()}


def _empty_series() -> dict:
    cols = ["t", "z_ref", "Fd_hat", "F_applied", "g_op", "i_op"]
    cols += [f"{v}{k}" for v in ("gap", "i", "e") for k in range(1, 5)]
    return {c: [] for c in cols}


def claims_html(outcome) -> str:
    """The findings as the report has them: a mark (PASS or FAIL), the claim, what was measured."""
    rows = []
    for f in outcome.findings:
        mark = ('<b style="color:#1a7f37">PASS</b>' if f.ok else '<b style="color:#cf222e">FAIL</b>')
        rows.append(f'<tr><td style="vertical-align:top;padding:2px 8px 6px 0">{mark}</td>'
                    f'<td style="padding-bottom:6px">{html.escape(f.claim)}<br>'
                    f'<span style="color:#57606a">{html.escape(f.measured)}</span></td></tr>')
    good = sum(f.ok for f in outcome.findings)
    return (f'<div style="font-size:12.5px;line-height:1.3"><b>{html.escape(outcome.name)}: {good} of '
            f'{len(outcome.findings)} claims of the paper borne out</b>'
            f'<table style="border-collapse:collapse;margin-top:4px">{"".join(rows)}</table></div>')


def bode_data(folder: Path) -> tuple[dict, dict]:
    """The Bode curves and co-simulated points from the CSVs a Bode experiment wrote in ``folder``.

    Returns (curves, points): curves has "f" and, per mode name, gap/current magnitude [dB] and
    phase [deg]; points has "mode", "f", "gap_dB", "current_dB", "gap_deg", "current_deg" (the
    phase on the curve's branch: curve phase + the point's error).
    """
    import csv
    curves_csv = next(folder.glob("*_curves.csv"))
    points_csv = next(folder.glob("*_points.csv"))
    with open(curves_csv) as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], np.array(rows[1:], dtype=float)
    curves = {"f": body[:, 0]}
    for j, name in enumerate(head[1:], start=1):
        curves[name] = body[:, j]
    with open(points_csv) as fh:
        pts = list(csv.DictReader(fh))
    points = {k: [] for k in ("mode", "f", "gap_dB", "current_dB", "gap_deg", "current_deg", "colour")}
    from maglev.modes import MODES
    by_name = {v: k for k, v in MODES.items()}
    for p in pts:
        f, mode = float(p["f_Hz"]), p["mode"]
        points["mode"].append(mode)
        points["f"].append(f)
        points["gap_dB"].append(float(p["gap_measured_dB"]))
        points["current_dB"].append(float(p["current_measured_dB"]))
        for what in ("gap", "current"):
            ref = np.interp(np.log(f), np.log(curves["f"]), curves[f"{mode}_{what}_deg"])
            points[f"{what}_deg"].append(float(ref + float(p[f"{what}_error_deg"])))
        points["colour"].append(MODE_COLOURS.get(by_name.get(mode), "#444"))
    return curves, points


class Page:
    """One visitor's page in ``doc``; see the module docstring.

    Parameters
    ----------
    doc : bokeh.document.Document
    config : AppConfig
    schedule : callable or None
        How the runner's results reach the document's thread (default
        ``doc.add_next_tick_callback``; a test may call them at once).
    """

    def __init__(self, doc, config: AppConfig, schedule=None):
        self.doc, self.config = doc, config
        self.schedule = schedule or doc.add_next_tick_callback
        self.knobs = config.knobs
        self.form = K.Form(self.knobs)
        self.good: RunOutput | None = None      # the last good result, shown
        self.good_values: dict = {}             # the form's values that gave it
        self.sent_values: dict = {}             # the form's values of the newest request
        self.series: dict = {}
        self.quiet = False
        self.requested_at = 0.0
        self.last_redraw = None                 # change -> data replaced on the server [s]
        self.runner = Runner(config.fmu_dir, self._done, self._progress, config.limit)
        self._build()
        doc.add_root(self.layout)
        doc.title = "maglev tuning page"
        # closed off the server's thread: closing waits for a cancelled run to stop
        doc.on_session_destroyed(lambda ctx: threading.Thread(target=self.runner.close, daemon=True).start())
        self._start(config.experiment)

    # -- the widgets ---------------------------------------------------------------------
    def _build(self) -> None:
        opts = [(n, f"{n}: {e.title}") for n, e in EXPERIMENTS.items()]
        self.experiment = Select(title="experiment of the paper", value=self.config.experiment,
                                 options=opts, width=330, name="experiment")
        self.experiment.on_change("value", self._on_experiment)
        self.widgets, self.fields, self.group_tabs = {}, {}, {}
        tabs = []
        for group in K.GROUPS:
            items = [k for k in self.knobs.values() if k.spec.group == group]
            if not items:
                continue
            head, _, note = group.partition(" (")
            rows = [Div(text=f'<i style="color:#57606a">{html.escape(note.rstrip(")"))}</i>')] if note else []
            rows += [self._knob_widgets(k) for k in items]
            tab = TabPanel(child=column(*rows), title=head)
            self.group_tabs[group] = tab
            tabs.append(tab)
        self.tabs = Tabs(tabs=tabs, width=340, name="groups")
        self.save = Button(label="save CSV + command line", button_type="primary", width=200, name="save")
        self.save.on_click(self._on_save)
        self.reset = Button(label="experiment's values", width=120, name="reset")
        self.reset.on_click(self._on_reset)
        self.status = Div(text="", width=330, name="status",
                          styles={"white-space": "pre-wrap", "font-size": "12px"})
        self.command = Div(text="", width=330, name="command",
                           styles={"font-family": "monospace", "font-size": "11px", "word-break": "break-all"})
        left = column(self.experiment, row(self.save, self.reset), self.status, self.command, self.tabs,
                      width=350)
        self.source = ColumnDataSource(_empty_series(), name="series")
        self.run_pick = RadioButtonGroup(labels=["-"], active=0, name="run", visible=False)
        self.run_pick.on_change("active", lambda attr, old, new: self._show_run(new))
        self.plots = self._time_plots()
        self.bode_curves = ColumnDataSource({"f": []}, name="bode_curves")
        self.bode_points = ColumnDataSource({k: [] for k in ("mode", "f", "gap_dB", "current_dB", "gap_deg",
                                                             "current_deg", "colour")}, name="bode_points")
        self.bode = self._bode_plots()
        self.claims = Div(text="", width=430, name="claims")
        self.heading = Div(text="", width=700, name="heading", styles={"font-size": "14px"})
        right = column(self.heading, self.run_pick, self.plots, self.bode)
        self.layout = row(left, right, self.claims)

    def _knob_widgets(self, k: K.Knob):
        label = f"{k.spec.label} [{k.shown_unit}]" if k.shown_unit and not k.is_choice else k.spec.label
        if k.is_choice:
            w = Select(title=label, options=[(str(v), str(t)) for v, t in k.spec.choices], width=310,
                       name=f"knob:{k.name}", description=k.description or None)
            w.on_change("value", partial(self._on_choice, k.name))
            self.widgets[k.name] = w
            return w
        lo, hi = (x * k.spec.scale for x in k.span)
        step = _nice_step((hi - lo) / 100.0)
        w = Slider(title=label, start=lo, end=hi, value=lo, step=step, width=215, name=f"knob:{k.name}",
                   format="0[.]00[0]")
        w.on_change("value", partial(self._on_slider, k.name))
        f = TextInput(value="", width=85, name=f"field:{k.name}", margin=(18, 5, 5, 5))
        f.on_change("value", partial(self._on_field, k.name))
        self.widgets[k.name], self.fields[k.name] = w, f
        return row(w, f)

    def _time_plots(self):
        kw = dict(width=700, height=215, tools="pan,box_zoom,wheel_zoom,reset,save",
                  toolbar_location="right")
        gaps = figure(title="gaps (poles 1-4), command, schedule cell", y_axis_label="gap [mm]", **kw)
        kw["x_range"] = gaps.x_range
        cur = figure(title="coil currents", y_axis_label="current [A]", **kw)
        volt = figure(title="coil voltages", y_axis_label="voltage [V]", **kw)
        force = figure(title="disturbance force: applied and estimated Fd_hat", y_axis_label="force [N]",
                       x_axis_label="time [s]", **kw)
        for k in range(1, 5):
            c = POLE_COLOURS[k - 1]
            gaps.line("t", f"gap{k}", source=self.source, color=c, legend_label=f"pole {k}")
            cur.line("t", f"i{k}", source=self.source, color=c, legend_label=f"pole {k}")
            volt.line("t", f"e{k}", source=self.source, color=c, legend_label=f"pole {k}")
        gaps.line("t", "z_ref", source=self.source, color="black", line_dash="dashed", legend_label="z_ref")
        gaps.line("t", "g_op", source=self.source, color="#888", line_dash="dotted", legend_label="cell centre")
        cur.line("t", "i_op", source=self.source, color="#888", line_dash="dotted", legend_label="cell centre")
        force.line("t", "F_applied", source=self.source, color="black", legend_label="applied")
        force.line("t", "Fd_hat", source=self.source, color="#d62728", line_dash="dashed",
                   legend_label="Fd_hat")
        for p in (gaps, cur, volt, force):
            _legend_outside(p)
        return column(gaps, cur, volt, force)

    def _bode_plots(self):
        from maglev.modes import MODES
        kw = dict(width=700, x_axis_type="log", tools="pan,box_zoom,wheel_zoom,reset,save")
        gm = figure(title="F_d to gap: magnitude", y_axis_label="dB re 1 m/N", height=210, **kw)
        kw["x_range"] = gm.x_range
        gp = figure(title="F_d to gap: phase", y_axis_label="deg", height=140, **kw)
        cm = figure(title="F_d to current: magnitude", y_axis_label="dB re 1 A/N", height=210, **kw)
        cp = figure(title="F_d to current: phase", y_axis_label="deg", x_axis_label="frequency [Hz]",
                    height=160, **kw)
        for mode, name in MODES.items():
            c = MODE_COLOURS[mode]
            for p, col in ((gm, "gap_dB_re_1m_per_N"), (gp, "gap_deg"), (cm, "current_dB_re_1A_per_N"),
                           (cp, "current_deg")):
                self.bode_curves.data[f"{name}_{col}"] = []
                p.line("f", f"{name}_{col}", source=self.bode_curves, color=c, legend_label=name)
        for p, col in ((gm, "gap_dB"), (gp, "gap_deg"), (cm, "current_dB"), (cp, "current_deg")):
            p.scatter("f", col, source=self.bode_points, color="colour", fill_color=None, size=8,
                      legend_label="co-simulated FMUs")
        for p in (gm, gp, cm, cp):
            _legend_outside(p)
        return column(gm, gp, cm, cp, visible=False)

    # -- changes ---------------------------------------------------------------------------
    def _on_experiment(self, attr, old, new) -> None:
        if new not in EXPERIMENTS:
            self._say(f"no experiment {str(new)[:40]!r}", error=True)
            return
        self._start(new)

    def _start(self, name: str) -> None:
        self.form = K.Form(self.knobs)
        self.baseline_pending = True
        bode = is_bode(name)
        for group, tab in self.group_tabs.items():
            tab.disabled = bode and group == K.GROUPS[1]        # a Bode figure plans its own force
        self._request()

    def _on_slider(self, name, attr, old, new) -> None:
        if self.quiet:
            return
        k = self.knobs[name]
        new = float(f"{float(new):.10g}")           # the slider's steps, without binary noise
        self._set(name, repr(new), field_text=k.shown(new / k.spec.scale), from_slider=True)

    def _on_field(self, name, attr, old, new) -> None:
        if self.quiet or not str(new).strip():      # a field emptied on the way to a new value
            return
        self._set(name, new, field_text=None)

    def _on_choice(self, name, attr, old, new) -> None:
        if self.quiet:
            return
        if new == "":
            self.form.values.pop(name, None)
            self._request()
            return
        self._set(name, new, field_text=None)

    def _set(self, name: str, text, field_text, from_slider: bool = False) -> None:
        try:
            value = self.form.set(name, text)
        except K.FormError as err:
            self._say(f"{err}\n(nothing was run; the plots show the last good result)", error=True)
            self._show_values()            # the widget back at the value in force
            return
        self.quiet = True
        try:
            k = self.knobs[name]
            if not k.is_choice:
                shown = value * k.spec.scale
                w = self.widgets[name]
                if not from_slider:                # a slider being dragged is not set back
                    w.start, w.end = min(w.start, shown), max(w.end, shown)
                    w.value = shown
                self.fields[name].value = field_text if field_text is not None else k.shown(value)
        finally:
            self.quiet = False
        self._request()

    def _on_reset(self) -> None:
        self.form.values.clear()
        self._show_values()
        self._request()

    def _request(self) -> None:
        name = self.experiment.value
        overrides = self.form.overrides()
        self.requested_at = time.perf_counter()
        self.sent_values = dict(self.form.values)
        self.runner.submit(Request(name, overrides))
        self._say(f"running {name} ...")

    # -- results (on the document's thread) ---------------------------------------------------
    def _done(self, out) -> None:
        self.schedule(partial(self._show, out))

    def _progress(self, text: str) -> None:
        self.schedule(partial(self._say, text))

    def _show(self, out) -> None:
        if isinstance(out, Failure):
            # back to the knobs of the last good result, which the plots show
            self.form.values = dict(self.good_values)
            self._show_values()
            head = {"input": "refused", "fmu": "FMU error", "error": "error"}[out.kind]
            self._say(f"{head}: {out.message}\n(the knobs and plots are back at the last good result)",
                      error=True)
            return
        if out.request.name != self.experiment.value:
            return
        self.good, self.good_values = out, dict(self.sent_values)
        if self.baseline_pending:
            # the experiment's values, from its runs; a knob the visitor moved before this first
            # result came stays "as the experiment has it" (its value in the runs was the visitor's)
            base = K.baseline_of(self.knobs, out.scenarios)
            for name in self.form.values:
                base[name] = None
            self.form.baseline = base
            self.baseline_pending = False
            self._show_values()
        bode = is_bode(out.request.name)
        self.plots.visible, self.bode.visible = not bode, bode
        if bode:
            curves, points = bode_data(out.folder)
            self.bode_curves.data = curves
            self.bode_points.data = points
            self.run_pick.visible = False
        else:
            self.series = {r.scenario.name: series_of(r) for r in out.results}
            labels = list(self.series)
            active = self.run_pick.active if self.run_pick.labels == labels else 0
            self.run_pick.labels = labels
            self.run_pick.visible = len(labels) > 1
            self.run_pick.active = active
            self._show_run(active)
        self.claims.text = claims_html(out.outcome)
        title = EXPERIMENTS[out.request.name].title
        self.heading.text = f"<b>{html.escape(out.request.name)}</b>: {html.escape(title)}"
        self.last_redraw = time.perf_counter() - self.requested_at
        self.command.text = html.escape(K.shell_line(self.command_argv()))
        self._say(f"{out.request.name}: ran in {out.wall_time:.2f} s (change to new data: "
                  f"{self.last_redraw:.2f} s)")

    def _show_run(self, index: int) -> None:
        names = list(self.series)
        if names and isinstance(index, int) and index >= 0:     # the browser's index, checked
            self.source.data = self.series[names[min(index, len(names) - 1)]]

    def _show_values(self) -> None:
        """Put the form's values (the visitor's, else the experiment's) into the widgets."""
        self.quiet = True
        try:
            for name, k in self.knobs.items():
                v = self.form.value(name)
                w = self.widgets[name]
                if k.is_choice:
                    opts = [(str(c), str(t)) for c, t in k.spec.choices]
                    if v is None:
                        opts = [("", AS_EXPERIMENT)] + opts
                    w.options = opts
                    w.value = "" if v is None else str(v)
                    continue
                f = self.fields[name]
                if v is None:
                    f.value, f.placeholder = "", AS_EXPERIMENT
                    continue
                shown = v * k.spec.scale
                w.start, w.end = min(k.span[0] * k.spec.scale, shown), max(k.span[1] * k.spec.scale, shown)
                w.value = shown
                f.value = k.shown(v)
        finally:
            self.quiet = False

    def _say(self, text: str, error: bool = False) -> None:
        colour = "#cf222e" if error else "#24292f"
        self.status.text = f'<span style="color:{colour}">{html.escape(text)}</span>'

    # -- saving ----------------------------------------------------------------------------
    def command_argv(self, out_dir=None) -> list:
        """The ``cosim run`` command line of the shown result."""
        out = self.good
        return K.command_line(out.request.name, K.relative(self.config.fmu_dir), out.request.overrides,
                              out_dir)

    def _on_save(self) -> None:
        if self.good is None:
            self._say("nothing to save yet", error=True)
            return
        stamp = time.strftime("%Y%m%d-%H%M%S")
        folder = self.config.out_dir / f"{self.good.request.name}-{stamp}"
        n = 1
        while folder.exists():
            n += 1
            folder = self.config.out_dir / f"{self.good.request.name}-{stamp}-{n}"
        paths = self.good.save(folder)
        argv = self.command_argv(K.relative(folder) / "cosim-run")
        line = K.shell_line(argv)
        (folder / "command.sh").write_text("#!/bin/sh\n# the run saved here, again with cosim run\n" + line + "\n")
        self._say(f"saved {len(paths)} CSV file(s) and command.sh in {K.relative(folder)}")


def _legend_outside(p) -> None:
    """The plot's legend to the right of its frame, small; a click on an entry hides its line."""
    legend = p.legend[0]
    legend.label_text_font_size = "10px"
    legend.spacing, legend.padding, legend.margin = 0, 2, 2
    legend.click_policy = "hide"
    p.add_layout(legend, "right")
    p.title.text_font_size = "12px"


def _nice_step(x: float) -> float:
    """1, 2 or 5 times a power of ten, at most ``x``."""
    if x <= 0:
        return 1.0
    e = 10.0 ** np.floor(np.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * e <= x:
            return float(m * e)
    return float(e)
