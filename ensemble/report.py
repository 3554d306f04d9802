"""The figures of a run folder and the HTML index that shows them with the motion table.

Which figures a run gets follows its sweep's ``[report]`` table (``swept``, ``cascade_dofs``,
``compare``, ``at``, ``regime``) and what the run holds: spectrum cascades (waterfall and
heat map, one per case and DOF) and waveform / orbit / contact comparisons need recorded
histories; bifurcation diagrams need Poincare samples; a regime map needs two swept axes.
Every run gets the rotor's Campbell diagram.
"""

from __future__ import annotations

import functools
import html
import os
import tomllib
from functools import partial
from pathlib import Path

import numpy as np

from .engine.variants import ordered_cases
from .figures.style import save
from .model.channels import Channels
from .study.contents import is_one_axis, report_config
from .study.tables import Tables

FIG_DIR = "figures"
INDEX_FILE = "index.html"
CAMPBELL_MODES = 8


@functools.lru_cache(maxsize=4)
def _campbell_data(text: str) -> tuple:
    """The Campbell table and critical speeds of the rotor file ``text`` (61 speeds up to 13
    omega_n1, 8 damped modes: about 100 eigen-solves of the full model), once per rotor
    in a process: a command running several sweeps of one rotor reports each."""
    from .model.assembly import RotorModel
    from .model.modal import campbell, critical_speeds
    from .model.rotor_file import parse_rotor

    model = RotorModel(parse_rotor(tomllib.loads(text), "run folder", text))
    top = 2 * 6.5 * model.omega_n1_rpm
    table = campbell(model.matrices(), np.linspace(0, top, 61), n_modes=CAMPBELL_MODES)
    return table, critical_speeds(model.matrices(), max_rpm=top)


def _campbell_figure(text: str):
    """The Campbell diagram of the rotor file ``text``."""
    from .figures.linear import campbell_figure

    table, crit = _campbell_data(text)
    return campbell_figure(table.copy(), crit)


def write_report(out, tables: Tables, claims: Claims | None = None,
                 writes: bool = True) -> Path:
    """Write every figure the run supports under ``out/figures``, the interactive atlas
    (``ensemble.explorer``: ``out/atlas.html``) where the run has a regime map or a
    bifurcation diagram, and ``out/index.html``.
    Of the variants table alone (``report_tables`` of a run too large to hold): the regime
    maps, the Campbell diagram and the index (with counts, not a row per variant); no
    multi-start, continuation or sensitivity figures, which read the whole tables.

    Several processes can draw one report together (``rotor-ensemble run`` draws its last
    sweep's so): each is given the same ``claims`` and draws the figures it claims first
    (:class:`Claims`); one of them ``writes`` the tables beside the figures (attractors,
    sensitivity), the atlas and the index, the others (``writes=False``) draw figures
    only. Every process lists the same figures."""
    from .explorer.page import write_atlas
    from .figures import html as html_index

    out = Path(out)
    figdir = out / FIG_DIR
    figdir.mkdir(parents=True, exist_ok=True)
    add = _FigureList(writes)
    att = _list_figures(out, tables, add)
    # The atlas first: the figures that follow are shared out as they come, so the
    # process that writes it draws fewer of them.
    atlas = write_atlas(out, tables, att) if writes else None
    for name, make in add.makers:
        if claims is None or claims.take(name):
            save(make(), figdir / name)
    if not writes:
        return out / INDEX_FILE
    links = [(atlas.name, "Interactive atlas (hover and click the cells)")] if atlas else []
    return html_index.write_index(out, add.figs, tables.variants,
                                  title=tables.meta.get("sweep_title", "rotor-ensemble run"),
                                  links=links)


class _FigureList:
    """The report's figures as they are listed: ``add(make, name, title, caption)``;
    ``writes``: this process writes the tables the figures read (attractors,
    sensitivity)."""

    def __init__(self, writes: bool):
        self.writes = writes
        self.figs: list[tuple[str, str, str]] = []  # (title, path in the folder, caption)
        self.makers: list[tuple[str, object]] = []  # (file name, make: () -> figure)

    def __call__(self, make, name: str, title: str, caption: str) -> None:
        self.makers.append((name, make))
        self.figs.append((title, f"{FIG_DIR}/{name}", caption))


class Claims:
    """The figures of one report that several processes draw together: a figure is drawn
    by the process that creates its marker in ``folder`` first (``O_CREAT | O_EXCL`` is
    atomic), so the figures go to whichever process is free, however long each takes."""

    def __init__(self, folder):
        self.folder = Path(folder)

    def take(self, name: str) -> bool:
        """True for the first caller of ``name``, False for every later one."""
        try:
            os.close(os.open(self.folder / name, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return False
        return True


def write_report_one_thread(target: Path, tables, claims=None, writes: bool = True
                            ) -> Path:
    """``write_report`` with BLAS on one thread (it runs beside the worker processes)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return write_report(target, tables, claims, writes)


def _write_share(target: Path, claims) -> Path:
    """The figures of the run folder ``target`` that this process claims first (a
    helper's share of ``write_report_with``), from the tables as the folder holds them."""
    from .study.contents import report_tables

    return write_report_one_thread(target, report_tables(target), claims, False)


def _room_for_a_copy(tables) -> bool:
    """Whether a second process can hold its own copy of ``tables``: their frames take
    less than half the memory this machine has available (``ensemble.study.plan.
    available_memory``)."""
    from .study.plan import available_memory
    from .study.tables import TABLE_NAMES

    size = sum(int(getattr(tables, name).memory_usage(index=True).sum())
               for name in TABLE_NAMES)
    return 2 * size < available_memory()


def write_report_with(helper, target: Path, tables) -> Path:
    """The report of the run folder ``target``, drawn by this process and the process pool
    ``helper`` together (``ensemble.report.Claims``: each figure by whichever is free; the
    helper reads the tables from the folder); by this process alone where a second copy
    of the tables would not fit in memory. Returns its index."""
    import shutil
    import tempfile

    if not _room_for_a_copy(tables):
        return write_report_one_thread(target, tables)
    folder = tempfile.mkdtemp(prefix="rotor-ensemble-claims-")
    try:
        claims = Claims(folder)
        other = helper.submit(_write_share, target, claims)
        index = write_report_one_thread(target, tables, claims)
        other.result()  # its figures are in the folder before the report is named
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return index


def _list_figures(out: Path, tables: Tables, add):
    """Every figure of the report, to ``add``; the attractor table of a multi-start run
    (None otherwise)."""
    from .figures import bifurcation, cascade, waveforms

    cfg = report_config(tables)
    ch = Channels.of_meta(tables.meta)
    v, h, p = tables.variants, tables.histories, tables.poincare
    sweep = cfg["swept"]
    cases = ordered_cases(v.case)
    one_axis = is_one_axis(v, tables.meta, sweep)
    if len(h) and one_axis:
        for case in cases:
            for dof in cfg["cascade_dofs"]:
                t = cascade.cascade_table(v, h, case=case, dof=dof, sweep=sweep)
                if not len(t):
                    continue
                what = f"{waveforms.case_name(case)}, {dof}"
                add(partial(cascade.waterfall_figure, t, sweep=sweep, dof=dof),
                    f"cascade_{case}_{dof}_waterfall.png", f"Spectrum cascade: {what}",
                    "Amplitude spectra of the recorded window, dimensionless by the largest "
                    "component of the cascade.")
                add(partial(cascade.cascade_heatmap, t, sweep=sweep, dof=dof),
                    f"cascade_{case}_{dof}_heatmap.png", f"Spectrum cascade (map): {what}",
                    "The same cascade as a map (log colour); thin lines: 1x/2, 1x, 2x.")
        for pair in cfg["compare"]:
            if not set(pair) <= set(cases):
                continue
            for value in cfg["at"]:
                name = f"compare_{pair[0]}_{pair[1]}_{sweep}_{value:g}.png"
                add(partial(waveforms.comparison_figure, v, h, value, cases=tuple(pair),
                            sweep=sweep),
                    name, f"{' vs '.join(waveforms.case_name(c) for c in pair)}, "
                    f"{sweep} = {value:g}", f"Time waveform of {ch.rub_y}, orbit at node "
                    f"{ch.rub_node}, normal "
                    "contact force and contact state, two cases overlaid.")
        loose = [c for c in ("looseness", "coupled") if c in cases]
        for value in cfg["at"] if loose else []:
            add(partial(waveforms.pedestal_figure, v, h, value, cases=tuple(loose), sweep=sweep),
                f"pedestal_{sweep}_{value:g}.png", f"Pedestal, {sweep} = {value:g}",
                "Pedestal displacement y_p (lifted intervals as a band per case along the "
                "top) and the orbit at "
                f"node {ch.bearing_node}.")
    if len(p) and one_axis:
        for dof in cfg["cascade_dofs"]:
            add(partial(bifurcation.bifurcation_figure, v, p, dof=dof, sweep=sweep),
                f"bifurcation_{dof}_{sweep}.png", f"Bifurcation diagram: {dof} against {sweep}",
                "Poincare samples (once per revolution) of the recorded window.")
    att = _run_figures(out, tables, cfg, cases, add)
    text = tables.meta.get("rotor_toml")
    if text:
        add(partial(_campbell_figure, text), "campbell.png", "Campbell diagram",
            f"Campbell diagram of the rotor (damped modes, first {CAMPBELL_MODES}), "
            "synchronous critical speeds")
    return att


def _run_figures(out: Path, tables: Tables, cfg: dict, cases: list[str], add):
    """The figures of the run as a whole: regime maps (or a multi-start run's multistable
    cells and basins), a continuation's hysteresis, a sampled design's sensitivity. Of the
    variants table alone (a run too large to hold): the regime maps only. Returns a
    multi-start run's attractor table (else None)."""
    from .study.refine import map_rows

    meta = tables.meta
    whole = not meta.get("variants_only")
    att = None
    if (meta.get("starts") or 1) == 1:
        _regimes(map_rows(tables.variants, meta), cfg.get("regime"), cases, add)
    elif whole:
        att = _multistart(out, tables, cfg, cases, add)
    if whole and meta.get("continue_axis"):
        _continuation(out, tables, cfg, add)
    if whole:
        _sensitivity(out, tables, add)
    return att


def _regimes(v, reg: dict | None, cases: list[str], add) -> None:
    """Regime maps over the [report] regime axes: one per case, or small multiples over a
    third axis (``facet``) with the regime shares."""
    from .figures import regime, waveforms

    facet = (reg or {}).get("facet")
    if reg and facet and {reg["x"], reg["y"], facet} <= set(v.columns):
        _facets(v, reg, cases, add)
    elif reg and {reg["x"], reg["y"]} <= set(v.columns):
        for case in cases:
            add(partial(regime.regime_map, v, x=reg["x"], y=reg["y"], case=case),
                f"regime_{case}_{reg['x']}_{reg['y']}.png",
                f"Regime map: {waveforms.case_name(case)}",
                "Motion type over the two swept axes; hatched cells touch the stop; grey "
                "cross-hatched cells have a label that is not robust (another label at half "
                "the step or from a nudged start)." + _REFINED_NOTE * ("computed" in v))

_REFINED_NOTE = (" An adaptive map: thin outlines mark the cells computed, dense where the "
                 "watched labels change; every other cell is filled from the smallest "
                 "computed cell that covers it. A region smaller than the coarse spacing "
                 "can be missed.")


def _multistart(out: Path, tables: Tables, cfg: dict, cases: list[str], add):
    """Multistable cells on the regime map, and the basins of the most evenly split cells;
    returns the attractor table."""
    from .figures import basins, waveforms
    from .study.attractors import attractor_table, write_attractors

    # Grouped anew from the tables (and attractors.parquet rewritten): cheap, and the
    # figures never show an older grouping than the table beside them.
    att = (write_attractors(out, tables) if add.writes and (out / "variants.parquet").exists()
           else attractor_table(tables))
    v = tables.variants
    reg = cfg.get("regime")
    if reg and {reg["x"], reg["y"]} <= set(v.columns):
        for case in cases:
            add(partial(basins.multistability_map, v, att, reg["x"], reg["y"], case),
                f"multistable_{case}_{reg['x']}_{reg['y']}.png",
                f"Multistable cells: {waveforms.case_name(case)}",
                f"Colour: the motion from rest (start 0); dotted cells: more than one "
                f"attractor among the {tables.meta['starts']} starts (attractors.parquet).")
    chosen = [basins.cell_at(att, where) for where in cfg.get("basins", [])]
    for cell in chosen or basins.pick_cells(att, n=2):
        add(partial(basins.basin_figure, v, att, cell), f"basins_cell{cell}.png",
            f"Basins of cell {cell}", "Basin share of each attractor, and the starts "
            "(displacement and velocity at the rub node) coloured by the attractor they "
            "end on.")
    return att


def _continuation(out: Path, tables: Tables, cfg: dict, add) -> None:
    """Hysteresis (amplitude up and down with the jumps) and up/down bifurcation diagrams."""
    from .figures import hysteresis
    from .study.continuation import chain_keys, find_jumps

    meta = tables.meta
    axis = meta["continue_axis"]
    axes = list(meta.get("axes") or {})
    keys = meta.get("chain_keys") or chain_keys(tables.variants, axis, axes)
    pp = f"pp_{Channels.of_meta(meta).rub_y}_m"
    jumps = find_jumps(tables.variants, axis, keys, pp)
    add(partial(hysteresis.hysteresis_figure, tables.variants, jumps, axis, axes, keys=keys),
        f"hysteresis_{axis}.png", f"Run-up and run-down against {axis}",
        "Peak-to-peak amplitude at the rub node; arrows: the jumps (jumps.parquet).")
    for dof in cfg["cascade_dofs"]:
        add(partial(hysteresis.bifurcation_updown, tables.variants, tables.poincare, axis, axes,
                                                  dof, keys=keys),
            f"bifurcation_updown_{dof}_{axis}.png", f"Bifurcation diagram up and down: {dof}",
            "Poincare samples of the run-up (filled) and run-down (open).")


def _facets(v, reg: dict, cases: list[str], add) -> None:
    """A three-axis atlas: regime small multiples over ``facet`` and the regime shares."""
    from .figures import facets, waveforms

    x, y, facet = reg["x"], reg["y"], reg["facet"]
    for case in cases:
        name = waveforms.case_name(case)
        add(partial(facets.regime_facets, v, x, y, facet, case=case),
            f"regime_{case}_{x}_{y}_by_{facet}.png", f"Regime maps by {facet}: {name}",
            f"Motion type over {x} and {y}, one panel per value of {facet} (same axes and "
            "colours); hatched cells touch the stop, the thick line is the rub boundary."
            + _REFINED_NOTE * ("computed" in v))
        add(partial(facets.regime_shares, v, facet, case=case), f"regime_shares_{case}_{facet}.png",
            f"Regime shares against {facet}: {name}",
            f"Share of the {x}-{y} cells in each motion type for each {facet}; line: share "
            "of cells where the rotor touches the stop.")


def _sensitivity(out: Path, tables: Tables, add) -> None:
    """Index bars, the Morris plane and output-parameter scatter plots of a sampled run, one
    set per copy of the design (case x fixed axis values)."""
    from .analysis.design import design_of_meta
    from .analysis.sensitivity import group_columns
    from .figures import sensitivity as fig
    from .study.export import read_parquet
    from .study.sensitivity import load_sensitivity, sensitivity, write_sensitivity
    from .study.sequential import CONVERGENCE_FILE

    design = design_of_meta(tables.meta)
    if design is None:
        return
    table = load_sensitivity(out)
    if table is None:
        table = (write_sensitivity(out, tables)
                 if add.writes and (out / "variants.parquet").exists() else sensitivity(tables))
    groups = group_columns(tables.variants, design, tables.meta.get("axes") or ())
    conv_path = out / CONVERGENCE_FILE
    conv = read_parquet(conv_path)[0] if design.grows and conv_path.exists() else None
    for key, _ in table.groupby(groups, sort=True) if groups else [((), table)]:
        key = key if isinstance(key, tuple) else (key,)
        group = dict(zip(groups, key, strict=True))
        tag = "_".join(f"{k}{v:g}" if not isinstance(v, str) else v for k, v in group.items())
        title = fig.group_title(group)
        add(partial(fig.index_bars, table, group, design), f"sensitivity_bars_{tag}.png",
            f"Sensitivity indices: {title}",
            f"{fig.METHOD_INDICES[design.method]} of each output, per sampled parameter; "
            "error bars are 95 % bootstrap intervals; pale hatched bars are not trusted "
            "(interval wider than the target, or outside [0, 1] beyond it). Table: "
            "sensitivity.parquet.")
        if conv is not None:
            outs = list(design.outputs or dict.fromkeys(conv.output))
            add(partial(fig.convergence, conv, group, design, outs),
                f"sensitivity_convergence_{tag}.png",
                f"Indices against N: {title}", "The leading indices of each watched output "
                "at each wave of the growing design (sensitivity_convergence.parquet).")
        if design.method == "morris":
            add(partial(fig.morris_plane, table, group, design), f"sensitivity_morris_{tag}.png",
                f"Morris mu*-sigma plane: {title}",
                "Far from the origin: influential; above the dashed line sigma = mu*: the "
                "effect depends on the other parameters or is non-linear.")
        add(partial(fig.scatter_grid, tables.variants, group, design),
            f"sensitivity_scatter_{tag}.png", f"Outputs against parameters: {title}",
            "One dot a run of the design, coloured by its motion type.")


def write_parent_index(out, names: list[str]) -> Path:
    """An index of several run folders (one per sweep) under ``out``, with the count of
    motion types per case of each."""
    from .study.store import load_variants

    out = Path(out)
    parts = []
    for name in names:
        t = load_variants(out / name, ["case", "motion"])
        counts = t.variants.groupby(["case", "motion"]).size().unstack(fill_value=0)
        parts.append(f'<h2><a href="{html.escape(name)}/index.html">'
                     f'{html.escape(t.meta.get("sweep_title", name))}</a></h2>'
                     f'<p>{len(t.variants)} variants; motion types by case:</p>'
                     + counts.to_html(border=0))
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>rotor-ensemble studies"
            "</title><style>body{font-family:sans-serif;max-width:60em;margin:2em auto}"
            "td,th{padding:0.2em 0.6em;text-align:right}</style></head><body>"
            "<h1>rotor-ensemble studies</h1>" + "".join(parts) + "</body></html>")
    path = out / "index.html"
    path.write_text(page)
    return path
