"""The interactive atlas of a run: a Bokeh document written as one standalone ``atlas.html``.

Bokeh, not Plotly: its glyphs take hatch patterns, so the page marks cells that touch the
stop and cells whose label is not robust as the static maps do; a standalone file carries
BokehJS inline (no CDN, no server); and tap, hover and widget callbacks are ``CustomJS``
on its own models, so the only hand-written script (``atlas.js``) moves data, never draws.

The page holds every cell's hover values; a click loads that variant's detail file
(``ensemble.explorer.details``) and fills the detail panel: orbit at the rub node with its
Poincare points and the stop, Poincare section (y, y'), spectrum with the labelled
peaks, time history and the contact force with the contact state.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from ..figures.regime import MISSING_COLOUR, MOTION_COLOURS, category_order, legend_text
from ..figures.waveforms import CASE_NAMES
from ..model.channels import Channels
from ..study.refine import map_rows
from . import details
from .cells import (
    BifurcationPanel,
    Hover,
    MapPanel,
    bifurcation_panels,
    map_panels,
    motion_codes,
    plain_label,
)

FILE = "atlas.html"
INLINE_BYTES = 20_000_000  # ``atlas()`` in a notebook carries details up to this size inline
# The largest run that gets an atlas page: its hover values are about 60 bytes a cell in
# the page, which a browser holds whole (100 000 cells: a 2.4 MB page).
MAX_VARIANTS = 1_000_000
# Sizes (CSS px) for a laptop screen: map with its legend, and the panel side by side in
# about 1340 px.
MAP_SIZE = (720, 470)
LEGEND_WIDTH = 150  # about what a map's legend takes of its width
PANEL_SIZE = (300, 250)
THUMB_SIZE = (140, 105)
TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
PANEL_TOOLS = {"tools": TOOLS, "toolbar_location": "above"}
TICK_LABELS = 12  # the most labelled ticks along a map's axis

# The tables' columns that the atlas reads from a run too large to hold.
COLUMNS = ("variant_id", "case", "motion", "period", "label_robust", "robust_note",
           "decided_by", "rub_contact", "diverged", "speed_rpm", "gap", "record",
           "motion_period_residual", "motion_zero_one_K", "motion_lyapunov_per_rev",
           "motion_broadband", "start", "cell")

NUMBER_JS = """
if (value === null || value === undefined || Number.isNaN(value)) return "–";
if (!Number.isFinite(value)) return value > 0 ? "∞" : "-∞";
return String(Number(Number(value).toPrecision(6)));
"""
TEXT_JS = "return value < 0 ? '–' : names[value];"


def _script() -> str:
    return resources.files("ensemble.explorer").joinpath("atlas.js").read_text()


def _hover_data(h: Hover, rows: np.ndarray | None = None) -> dict:
    """The hover values as data-source columns (``rows``: repeat rows, one per point)."""
    take = (lambda a: a) if rows is None else (lambda a: a[rows])
    data = {k: take(v) for k, v in h.numbers.items()}
    data.update({k: take(c.codes) for k, c in h.texts.items()})
    return data


def _tooltips(h: Hover):
    """The hover template (a table row per field) and its formatters."""
    from bokeh.models import CustomJSHover

    number = CustomJSHover(code=NUMBER_JS)
    formatters, rows = {}, []
    for label, key in h.fields:
        formatters[f"@{{{key}}}"] = (CustomJSHover(args=dict(names=h.texts[key].names),
                                                   code=TEXT_JS)
                                     if key in h.texts else number)
        rows.append(f'<tr><th style="text-align:left;padding-right:6px">{label}</th>'
                    f'<td class="atlas-{key}">@{{{key}}}{{custom}}</td></tr>')
    html = ('<div class="atlas-tip"><div>variant <b class="atlas-variant_id">@variant_id'
            '</b></div><table>' + "".join(rows) + "</table></div>")
    return html, formatters


def _fields(h: Hover) -> list:
    """(label, key, names or None) for the panel's table (``atlas.js`` info)."""
    return [[label, key, h.texts[key].names if key in h.texts else None]
            for label, key in h.fields]


def _ticks(axis, values: np.ndarray, col: str) -> None:
    from bokeh.models import FixedTicker

    from ..figures.regime import tick_labels as tick_text

    step = max(1, int(np.ceil(len(values) / TICK_LABELS)))
    at = list(range(0, len(values), step))
    axis.ticker = FixedTicker(ticks=at)
    labels = tick_text(values[at], col)
    axis.major_label_overrides = {i: t for i, t in zip(at, labels, strict=True)}


class _Detail:
    """The detail panel: its data sources, figures and info box."""

    def __init__(self, ch: Channels, stop: str = "+y"):
        from bokeh.models import ColumnDataSource, Div, LinearAxis, Range1d, Span
        from bokeh.plotting import figure

        self.ch = ch
        s = {name: ColumnDataSource(data, name=f"atlas_{name}") for name, data in (
            ("orbit", {"y": [], "z": [], "t_s": []}), ("points", {"y": [], "z": []}),
            ("section", {"y": [], "vy": []}),
            ("spectrum", {"order": [], "amp": []}),
            ("peaks", {"order": [], "amp": [], "label": []}),
            ("wave", {"rev": [], "y": []}), ("force", {"rev": [], "F_N": [], "state": []}))}
        self.sources = s
        self.div = Div(text="<p><b>Click a cell or a point</b> for its orbit, Poincare "
                            "section, spectrum and time history.</p>",
                       width=2 * PANEL_SIZE[0], name="atlas_info")
        w, hgt = PANEL_SIZE
        node = ch.rub_node
        orbit = figure(width=w, height=hgt, title=f"Orbit at the rub node {node}",
                       x_axis_label=f"y{node} (µm)", y_axis_label=f"z{node} (µm)",
                       **PANEL_TOOLS)
        # The stop: a point contact at g0 along its direction, a line in the y-z plane.
        self.stop = Span(dimension="height" if stop[1] == "y" else "width", location=0.0,
                         line_color="#555555", line_dash="dashed", line_width=1.5,
                         visible=False, name="atlas_stop")
        self.stop_sign = -1.0 if stop[0] == "-" else 1.0
        orbit.add_layout(self.stop)
        orbit.line("y", "z", source=s["orbit"], color="#1f5fa8")
        orbit.scatter("y", "z", source=s["points"], size=4, color="#c0392b")
        section = figure(width=w, height=hgt, title=f"Poincare section at node {node}",
                         x_axis_label=f"y{node} (µm)", y_axis_label=f"y{node}' (mm/s)",
                         **PANEL_TOOLS)
        section.scatter("y", "vy", source=s["section"], size=4, color="#c0392b")
        spectrum = figure(width=w, height=hgt, title=f"Spectrum of y{node}",
                          x_axis_label="Frequency / running speed (-)",
                          y_axis_label="Amplitude (µm)", y_axis_type="log",
                          x_range=(0, details.SPECTRUM_ORDERS),
                          **PANEL_TOOLS)
        spectrum.line("order", "amp", source=s["spectrum"], color="#1f5fa8")
        spectrum.scatter("order", "amp", source=s["peaks"], marker="triangle", size=7,
                         color="#c0392b")
        spectrum.text("order", "amp", text="label", source=s["peaks"], y_offset=-5,
                      text_font_size="8pt", text_align="center", text_baseline="bottom")
        wave = figure(width=w, height=hgt, title=f"Time history of y{node}",
                      x_axis_label="Revolutions (-)", y_axis_label=f"y{node} (µm)",
                      **PANEL_TOOLS)
        wave.line("rev", "y", source=s["wave"], color="#1f5fa8")
        force = figure(width=2 * w, height=190, title="Rub contact: normal force and state",
                       x_axis_label="Revolutions (-)", y_axis_label="F_N (N)",
                       **PANEL_TOOLS)
        force.line("rev", "F_N", source=s["force"], color="#c0392b", legend_label="F_N")
        force.extra_y_ranges = {"state": Range1d(0.5, 3.5)}
        axis = LinearAxis(y_range_name="state", axis_label="state")
        axis.ticker = [1, 2, 3]
        axis.major_label_overrides = {1: "free", 2: "slide", 3: "stick"}
        force.add_layout(axis, "right")
        force.step("rev", "state", source=s["force"], y_range_name="state", color="#555555",
                   legend_label="contact state", mode="after")
        force.legend.location = "top_left"
        force.legend.label_text_font_size = "8pt"
        force.legend.background_fill_alpha = 0.6
        self.figures = [orbit, section, spectrum, wave, force]
        self.key = Div(text="Orbit: the last revolutions of the record (blue), the "
                            "once-per-revolution samples (red) and the stop (dashed line "
                            f"at {stop[0]}g0 along {stop[1]}). Spectrum: the recorded "
                            "window (blue) and the labelled peaks of the spectrum table "
                            "(red), the largest named.", width=2 * PANEL_SIZE[0],
                       styles={"font-size": "85%", "color": "#444"})

    def layout(self):
        from bokeh.layouts import column, row

        o, s, sp, w, f = self.figures
        return column(self.div, row(o, s), row(sp, w), f, self.key)

    def tap(self, fig, renderers: list, hover: Hover, ctx: dict, gap=None, glyph="rect"):  # noqa: PLR0913
        """A tap tool on ``renderers`` of ``fig`` that shows the tapped row in the panel and
        outlines it. It inspects, not selects: a selection would redraw every cell of a
        large map, and a second click on a cell shown before another one shows it again."""
        from bokeh.models import ColumnDataSource, TapTool

        mark = ColumnDataSource({"x": [], "y": []}, name=f"atlas_mark_{fig.name}")
        if glyph == "rect":
            fig.rect("x", "y", 1, 1, source=mark, fill_color=None, line_color="black",
                     line_width=2.5, level="overlay")
        else:  # (the overlay layer: the outline moves without a repaint of the cells)
            fig.scatter("x", "y", source=mark, size=11, fill_color=None, line_color="black",
                        line_width=2, level="overlay")
        fig.add_tools(TapTool(renderers=renderers, behavior="inspect",
                              callback=self.callback(hover, ctx, gap, mark)))
        return mark

    def callback(self, hover: Hover, ctx: dict, gap=None, mark=None):
        """The CustomJS of ``tap``."""
        from bokeh.models import CustomJS

        s = self.sources
        args = dict(div=self.div, orbit=s["orbit"], points=s["points"],
                    stop=self.stop, stop_sign=self.stop_sign, section=s["section"],
                    spectrum=s["spectrum"], peaks=s["peaks"], wave=s["wave"], force=s["force"],
                    fields=_fields(hover), base=ctx["base"], store=ctx.get("store"),
                    chunk=details.CHUNK, rub_y=self.ch.rub_y, gap=gap,
                    max_order=details.SPECTRUM_ORDERS, mark=mark)
        code = _script() + """
const src = cb_data.source;
const row = src.inspected.indices[0];
if (row === undefined) return;
if (mark) mark.data = {x: [src.data.x[row]], y: [src.data.y[row]]};
rotorAtlas.show({div, orbit, points, stop, stop_sign, section, spectrum, peaks, wave, force,
                 fields, base, store, chunk, rub_y, max_order,
                 gap: gap ? src.data[gap] : null}, src, row);
"""
        return CustomJS(args=args, code=code)


def _map_source(panel: MapPanel):
    from bokeh.models import ColumnDataSource

    c = panel.cells
    data = {"x": c["i"].to_numpy(np.float64), "y": c["j"].to_numpy(np.float64),
            "variant_id": c["variant_id"].to_numpy(np.int64),
            "code": c["code"].to_numpy(np.int32)}
    data.update(_hover_data(panel.hover))
    name = f"atlas_cells_{panel.case}" + (f"_{panel.facet_label}" if panel.facet else "")
    return ColumnDataSource(data, name=name)


def _columns(df: pd.DataFrame) -> dict:
    """A frame's columns as arrays (a data source of a frame would carry its index too)."""
    return {c: df[c].to_numpy() for c in df.columns}


def _colour_mapper():
    from bokeh.models import LinearColorMapper

    order = category_order()
    return LinearColorMapper(palette=[MOTION_COLOURS[c] for c in order], low=-0.5,
                             high=len(order) - 0.5, low_color=MISSING_COLOUR)


# The marks drawn over a map's cells, as the static maps draw them (ensemble.figures.regime,
# .basins): cell column (None: the grid points without a label) and glyph style; and what
# a legend swatch adds so that a mark over no cell colour still shows.
MARKS = {
    "not computed": (None, dict(fill_color=MISSING_COLOUR, line_color=None,
                                hatch_pattern="x", hatch_color="#bbbbbb")),
    "rotor touches the stop": ("contact", dict(fill_alpha=0, line_color=None,
                                               hatch_pattern="/", hatch_color="white",
                                               hatch_alpha=0.55)),
    "label not robust": ("shaky", dict(fill_color="#808080", fill_alpha=0.55,
                                       line_color=None, hatch_pattern="x",
                                       hatch_color="black", hatch_alpha=0.7)),
    "more than one attractor": ("multistable", dict(fill_alpha=0, line_color="black",
                                                    line_width=1.2, hatch_pattern=".",
                                                    hatch_color="black")),
}
LEGEND_ORDER = ("rotor touches the stop", "rub boundary", "label not robust", "not computed",
                "more than one attractor")
SWATCH = {"rotor touches the stop": dict(fill_color="#737373", fill_alpha=1.0),
          "more than one attractor": dict(fill_color="white", fill_alpha=1.0)}


def _marked(panel: MapPanel, column: str | None) -> pd.DataFrame:
    """The (i, j) cells of ``panel`` that carry a mark (``MARKS``): the computed cells
    where ``column`` is true, or the grid points without a label."""
    if column is None:
        return panel.missing
    c = panel.cells
    return c.loc[c[column] & (c["code"] >= 0), ["i", "j"]]


def _draw_panel(fig, panel: MapPanel, source, mapper) -> list:
    """Cells, marks and rub boundary of one panel; returns its renderers (the cells'
    first)."""
    from bokeh.models import ColumnDataSource
    from bokeh.transform import transform

    out = [fig.rect("x", "y", 1, 1, source=source, fill_color=transform("code", mapper),
                    line_color=None)]
    for column, style in MARKS.values():
        cells = _marked(panel, column)
        if len(cells):
            out.append(fig.rect("i", "j", 1, 1, source=ColumnDataSource(_columns(cells)),
                                hatch_scale=6, **style))
    if panel.boundary:
        xs = [[a[0], b[0]] for a, b in panel.boundary]
        ys = [[a[1], b[1]] for a, b in panel.boundary]
        out.append(fig.multi_line(xs, ys, line_color="black", line_width=2.5))
    return out


def _legend(fig, panels: list[MapPanel]) -> None:
    from bokeh.models import Legend, LegendItem

    present = set()
    for p in panels:
        present |= set(p.cells["code"][p.cells["code"] >= 0].tolist())
    order = category_order()
    # Legend swatches: renderers of one point at NaN (nothing on the map; a legend draws
    # no swatch for a renderer without data).
    nan = [float("nan")]
    items = [LegendItem(label=legend_text(order[k]), renderers=[fig.scatter(
        nan, nan, marker="square", size=12, fill_color=MOTION_COLOURS[order[k]],
        line_color=None)]) for k in sorted(present)]
    for label in LEGEND_ORDER:
        if label == "rub boundary":
            if any(p.boundary for p in panels):
                items.append(LegendItem(label=label, renderers=[fig.multi_line(
                    [nan], [nan], line_color="black", line_width=2.5)]))
            continue
        column, style = MARKS[label]
        if any(len(_marked(p, column)) for p in panels):
            swatch = fig.scatter(nan, nan, marker="square", size=12,
                                 **{**style, **SWATCH.get(label, {})})
            items.append(LegendItem(label=label, renderers=[swatch]))
    fig.add_layout(Legend(items=items, title="Motion", label_text_font_size="9pt",
                          click_policy="none"), "right")


def _map_tab(panels: list[MapPanel], detail: _Detail, ctx: dict):
    """A case's regime map; with a facet axis, one layer per facet value, a selector and
    small multiples that pick it."""
    from bokeh.layouts import column, gridplot, row
    from bokeh.models import ColumnDataSource, CustomJS, HoverTool, Select, TabPanel, TapTool
    from bokeh.plotting import figure

    first = panels[0]
    mapper = _colour_mapper()
    title = f"Motion regimes, {CASE_NAMES.get(first.case, first.case)}"
    fig = figure(width=MAP_SIZE[0], height=MAP_SIZE[1], title=title,
                 x_axis_label=plain_label(first.x), y_axis_label=plain_label(first.y),
                 x_range=(-0.5, len(first.xs) - 0.5), y_range=(-0.5, len(first.ys) - 0.5),
                 tools=TOOLS, name=f"atlas_map_{first.case}",
                 output_backend="webgl")
    fig.grid.visible = False
    _ticks(fig.xaxis[0], first.xs, first.x)
    _ticks(fig.yaxis[0], first.ys, first.y)
    layers, cell_renderers = [], []
    for k, panel in enumerate(panels):
        source = _map_source(panel)
        rs = _draw_panel(fig, panel, source, mapper)
        for r in rs:
            r.visible = k == 0
        layers.append(rs)
        cell_renderers.append(rs[0])
    tips, formatters = _tooltips(first.hover)
    gap = "p_gap" if "p_gap" in first.hover.numbers else None
    fig.add_tools(HoverTool(renderers=cell_renderers, tooltips=tips, formatters=formatters))
    mark = detail.tap(fig, cell_renderers, first.hover, ctx, gap)
    _legend(fig, panels)
    if first.facet is None:
        return TabPanel(child=fig, title=f"Map: {CASE_NAMES.get(first.case, first.case)}")
    labels = [p.facet_label for p in panels]
    select = Select(title=f"Facet: {plain_label(first.facet)}", value=labels[0],
                    options=labels, width=320, name=f"atlas_facet_{first.case}")
    select.js_on_change("value", CustomJS(args=dict(layers=layers, labels=labels, fig=fig,
                                                    title=title, mark=mark), code="""
const k = labels.indexOf(cb_obj.value);
layers.forEach((rs, i) => rs.forEach((r) => { r.visible = i === k; }));
mark.data = {x: [], y: []};  // the outlined cell was another facet's
fig.title.text = title + ", " + cb_obj.value;
"""))
    fig.title.text = f"{title}, {labels[0]}"
    thumbs = []
    for panel, label in zip(panels, labels, strict=True):
        t = figure(width=THUMB_SIZE[0], height=THUMB_SIZE[1], title=panel.facet_short,
                   x_range=fig.x_range, y_range=fig.y_range, toolbar_location=None,
                   tools="", min_border=2)
        t.axis.visible = False
        t.grid.visible = False
        t.title.text_font_size = "8pt"
        c = panel.cells
        t.rect("i", "j", 1, 1, source=ColumnDataSource(_columns(c[["i", "j", "code"]])),
               fill_color={"field": "code", "transform": mapper}, line_color=None)
        t.add_tools(TapTool(behavior="inspect", callback=CustomJS(
            args=dict(select=select, value=label), code="select.value = value;")))
        thumbs.append(t)
    per_row = max(1, MAP_SIZE[0] // THUMB_SIZE[0])
    small = gridplot([thumbs[i:i + per_row] for i in range(0, len(thumbs), per_row)],
                     toolbar_location=None)
    return TabPanel(child=column(row(select), fig, small),
                    title=f"Maps: {CASE_NAMES.get(first.case, first.case)} by "
                          f"{plain_label(first.facet).split(' (')[0]}")


def _bifurcation_tab(panel: BifurcationPanel, detail: _Detail, ctx: dict):
    from bokeh.models import ColumnDataSource, HoverTool, TabPanel
    from bokeh.plotting import figure
    from bokeh.transform import transform

    p = panel.points
    rows = p["row"].to_numpy()
    data = {"x": p["x"].to_numpy(), "y": p["y"].to_numpy(),
            "variant_id": p["variant_id"].to_numpy(), **_hover_data(panel.hover, rows)}
    motions = panel.hover.texts["motion"]
    per_motion = np.r_[motion_codes(pd.Series(motions.names, dtype=object)), -1]
    data["code"] = per_motion[data["motion"]]  # (code -1: the last entry, -1)
    tag = f"{panel.case}_{panel.dof}"
    source = ColumnDataSource(data, name=f"atlas_samples_{tag}")
    fig = figure(width=MAP_SIZE[0] - LEGEND_WIDTH, height=MAP_SIZE[1],
                 title=f"Bifurcation diagram, {CASE_NAMES.get(panel.case, panel.case)}: "
                       f"{panel.dof} once per revolution",
                 x_axis_label=plain_label(panel.sweep), y_axis_label=f"{panel.dof} (µm)",
                 tools=TOOLS, name=f"atlas_diagram_{tag}")
    r = fig.scatter("x", "y", source=source, size=5,
                    color=transform("code", _colour_mapper()))
    tips, formatters = _tooltips(panel.hover)
    gap = "p_gap" if "p_gap" in data else None
    # one tooltip: the samples of a chaotic variant lie closer than a marker, and all of
    # them would stack their (same) tooltip
    fig.add_tools(HoverTool(renderers=[r], tooltips=tips, formatters=formatters, limit=1))
    detail.tap(fig, [r], panel.hover, ctx, gap, glyph="circle")
    return TabPanel(child=fig, title=f"{panel.case} {panel.dof}")  # (short: a tab a DOF)


def _stop_direction(meta: dict) -> str:
    """Where the rub's stop is ('+y', '-y', '+z', '-z') on the run's rotor."""
    text = meta.get("rotor_toml")
    if not text:
        return "+y"
    import tomllib

    from ..model.rotor_file import parse_rotor

    return parse_rotor(tomllib.loads(text), "run folder", text).rub.direction


def build(tables, ctx: dict, attractors: pd.DataFrame | None = None):
    """The atlas document of ``tables`` (``ctx``: ``base`` URL of the detail files, and a
    ``store`` model whose text holds them inline, or None). None when the run has neither
    a regime map nor a bifurcation diagram."""
    from bokeh.layouts import column, row
    from bokeh.models import Div, Tabs

    from ..study.contents import is_one_axis, report_config

    v, meta = tables.variants, tables.meta
    ch = Channels.of_meta(meta)
    cfg = report_config(tables)
    detail = _Detail(ch, _stop_direction(meta))
    tabs = []
    reg = cfg.get("regime")
    if reg and {reg["x"], reg["y"]} <= set(v.columns):
        facet = reg.get("facet") if reg.get("facet") in v else None
        panels = map_panels(map_rows(v, meta), meta, reg["x"], reg["y"], facet, attractors)
        for case in dict.fromkeys(p.case for p in panels):
            tabs.append(_map_tab([p for p in panels if p.case == case], detail, ctx))
    sweep = cfg["swept"]
    if len(tables.poincare) and is_one_axis(v, meta, sweep):  # as the static diagrams
        for panel in bifurcation_panels(v, tables.poincare, meta, sweep, cfg["cascade_dofs"]):
            tabs.append(_bifurcation_tab(panel, detail, ctx))
    if not tabs:
        return None
    title = meta.get("sweep_title", "rotor-ensemble run")
    head = Div(text=f"<h2 style='margin:4px 0'>{title}: interactive atlas</h2><p style="
                    "'margin:2px 0'>Hover a cell or point for its label and parameters; "
                    "click it for the detail panel. Static figures: "
                    "<a href='index.html'>index.html</a>.</p>", width=1300)
    return column(head, row(Tabs(tabs=tabs), detail.layout()))


def _attractors(out: Path) -> pd.DataFrame | None:
    from ..study.attractors import FILE as ATT

    path = out / ATT
    return pd.read_parquet(path) if path.exists() else None


def atlas(run_dir, inline: bool | None = None, base: str | None = None):
    """The interactive atlas of ``run_dir`` as a Bokeh layout, for a notebook
    (``bokeh.io.show(ensemble.atlas(run_dir))``); the run's detail files are written
    first where they are missing. ``inline``: carry the details in the document (default:
    when they come to at most ``INLINE_BYTES``). Otherwise the page loads them from
    ``base``: by default the folder's ``file://`` address, which a page saved to a file
    (``bokeh.io.save``) can load; from a notebook served over HTTP, serve the run folder
    (``rotor-ensemble report DIR --serve``) and pass its address,
    ``base="http://127.0.0.1:8000/atlas_data/"``."""
    from ..study.contents import report_tables

    out = Path(run_dir)
    tables = _tables(out, report_tables(out))
    ks = sorted({details.chunk_of(i) for i in tables.variants["variant_id"]})
    if not all(details.chunk_file(out, k).exists() for k in ks):
        details.write_details(out, tables.variants, details.poincare_parts(out, tables),
                              tables.peaks, tables.histories, Channels.of_meta(tables.meta))
    size = sum(details.chunk_file(out, k).stat().st_size for k in ks)
    inline = size <= INLINE_BYTES if inline is None else inline
    ctx = {"base": base or (out / details.DATA_DIR).resolve().as_uri() + "/", "store": None}
    if inline:  # one model holds them, however many callbacks refer to it
        from bokeh.models import Div

        entries = {k: details.read_chunk(out, k) for k in ks}
        ctx["store"] = Div(text=json.dumps(entries), visible=False)
    return build(tables, ctx, _attractors(out))


def _tables(out: Path, tables):
    """``tables`` with what the atlas reads, for a run too large to hold: the variants
    table's ``COLUMNS``, and the spectrum peaks and histories of its recorded variants."""
    if not tables.meta.get("variants_only"):
        return tables
    import pyarrow.parquet as pq

    from ..study.store import load_variants

    t = load_variants(out, COLUMNS)
    if "record" in t.variants and t.variants["record"].any():
        ids = t.variants.loc[t.variants["record"], "variant_id"].tolist()
        for name in ("peaks", "histories"):
            setattr(t, name, pq.read_table(out / f"{name}.parquet",
                                           filters=[("variant_id", "in", ids)]).to_pandas())
    return t


def _document(root):
    """A document of ``root`` that sets ``window.rotorAtlasReady`` once BokehJS has drawn
    it (what a test or a script waits for)."""
    from bokeh.document import Document
    from bokeh.events import DocumentReady
    from bokeh.models import CustomJS

    doc = Document()
    doc.add_root(root)
    doc.js_on_event(DocumentReady, CustomJS(code="window.rotorAtlasReady = true;"))
    return doc


def write_atlas(out, tables, attractors: pd.DataFrame | None = None) -> Path | None:
    """Write ``out/atlas.html`` and its detail files ``out/atlas_data/``; None (and no
    files) for a run without a regime map or a bifurcation diagram, or of more than
    ``MAX_VARIANTS``. ``attractors``: a multi-start run's attractor table (default: the
    folder's ``attractors.parquet``, where there is one)."""
    from bokeh.embed import file_html
    from bokeh.resources import INLINE

    out = Path(out)
    n = len(tables.variants)
    if n > MAX_VARIANTS:
        print(f"  no atlas.html: {n:,} variants; it is made for at most {MAX_VARIANTS:,}")
        return None
    tables = _tables(out, tables)
    doc = build(tables, {"base": f"{details.DATA_DIR}/", "store": None},
                _attractors(out) if attractors is None else attractors)
    if doc is None:
        return None
    for old in (out / details.DATA_DIR).glob("c*.js"):  # an earlier report's
        old.unlink()
    details.write_details(out, tables.variants, details.poincare_parts(out, tables),
                          tables.peaks, tables.histories, Channels.of_meta(tables.meta))
    title = f"{tables.meta.get('sweep_title', 'rotor-ensemble run')}: atlas"
    page = file_html(_document(doc), INLINE, title)
    path = out / FILE
    path.write_text(page, encoding="utf-8")
    return path
