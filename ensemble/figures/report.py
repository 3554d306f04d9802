"""The figures of a run folder and the HTML index that shows them with the motion table.

Which figures a run gets follows its sweep's ``[report]`` table (``swept``, ``cascade_dofs``,
``compare``, ``at``, ``regime``) and what the run holds: spectrum cascades (waterfall and
heat map, one per case and DOF) and waveform / orbit / contact comparisons need recorded
histories; bifurcation diagrams need Poincare samples; a regime map needs two swept axes.
Every run gets the rotor's Campbell diagram.
"""

from __future__ import annotations

import html
import tomllib
from pathlib import Path

import numpy as np

from ..model.channels import Channels
from ..study.tables import Tables
from .style import save

FIG_DIR = "figures"


def _config(tables: Tables) -> dict:
    meta = tables.meta
    cfg = dict(meta.get("report") or {})
    axes = meta.get("axes") or {}
    ch = Channels.of_meta(meta)
    cfg.setdefault("swept", next(iter(axes), "gamma"))
    cfg.setdefault("cascade_dofs", [ch.rub_y])
    bad = [d for d in cfg["cascade_dofs"] if d not in ch.dofs]
    if bad:
        raise ValueError(f"[report].cascade_dofs: {bad[0]!r} is not an output of this rotor; "
                         f"allowed {', '.join(ch.dofs)} (rub node {ch.rub_node}, pedestal "
                         f"bearing node {ch.bearing_node})")
    cfg.setdefault("compare", [])
    cfg.setdefault("at", [])
    return cfg


def _campbell(tables: Tables, path: Path) -> str | None:
    from ..model.assembly import RotorModel
    from ..model.modal import campbell, critical_speeds
    from ..model.rotor_file import parse_rotor
    from .linear import campbell_figure

    text = tables.meta.get("rotor_toml")
    if not text:
        return None
    model = RotorModel(parse_rotor(tomllib.loads(text), "run folder", text))
    top = 2 * 6.5 * model.omega_n1_rpm
    table = campbell(model.matrices(), np.linspace(0, top, 61), n_modes=8)
    save(campbell_figure(table, critical_speeds(model.matrices(), max_rpm=top)), path)
    return f"Campbell diagram of the rotor (damped modes, first {8}), synchronous critical speeds"


def write_report(out, tables: Tables) -> Path:
    """Write every figure the run supports under ``out/figures`` and ``out/index.html``."""
    from . import bifurcation, cascade, regime, waveforms
    from . import html as html_index

    out = Path(out)
    figdir = out / FIG_DIR
    figdir.mkdir(parents=True, exist_ok=True)
    cfg = _config(tables)
    ch = Channels.of_meta(tables.meta)
    v, h, p = tables.variants, tables.histories, tables.poincare
    sweep = cfg["swept"]
    figs: list[tuple[str, str, str]] = []

    def add(fig, name: str, title: str, caption: str) -> None:
        save(fig, figdir / name)
        figs.append((title, f"{FIG_DIR}/{name}", caption))

    cases = [c for c in ("rub", "looseness", "coupled", "healthy") if c in set(v.case)]
    one_axis = sweep in v and v[sweep].nunique() > 1
    if len(h) and one_axis:
        for case in cases:
            for dof in cfg["cascade_dofs"]:
                t = cascade.cascade_table(v, h, case=case, dof=dof, sweep=sweep)
                if not len(t):
                    continue
                what = f"{waveforms.case_name(case)}, {dof}"
                add(cascade.waterfall_figure(t, sweep=sweep, dof=dof),
                    f"cascade_{case}_{dof}_waterfall.png", f"Spectrum cascade: {what}",
                    "Amplitude spectra of the recorded window, dimensionless by the largest "
                    "component of the cascade.")
                add(cascade.cascade_heatmap(t, sweep=sweep, dof=dof),
                    f"cascade_{case}_{dof}_heatmap.png", f"Spectrum cascade (map): {what}",
                    "The same cascade as a map (log colour); thin lines: 1x/2, 1x, 2x.")
        for pair in cfg["compare"]:
            if not set(pair) <= set(cases):
                continue
            for value in cfg["at"]:
                name = f"compare_{pair[0]}_{pair[1]}_{sweep}_{value:g}.png"
                add(waveforms.comparison_figure(v, h, value, cases=tuple(pair), sweep=sweep),
                    name, f"{' vs '.join(waveforms.case_name(c) for c in pair)}, "
                    f"{sweep} = {value:g}", f"Time waveform of {ch.rub_y}, orbit at node "
                    f"{ch.rub_node}, normal "
                    "contact force and contact state, two cases overlaid.")
        loose = [c for c in ("looseness", "coupled") if c in cases]
        for value in cfg["at"] if loose else []:
            add(waveforms.pedestal_figure(v, h, value, cases=tuple(loose), sweep=sweep),
                f"pedestal_{sweep}_{value:g}.png", f"Pedestal, {sweep} = {value:g}",
                "Pedestal displacement y_p (lifted intervals shaded) and the orbit at "
                f"node {ch.bearing_node}.")
    if len(p) and one_axis:
        for dof in cfg["cascade_dofs"]:
            add(bifurcation.bifurcation_figure(v, p, dof=dof, sweep=sweep),
                f"bifurcation_{dof}_{sweep}.png", f"Bifurcation diagram: {dof} against {sweep}",
                "Poincare samples (once per revolution) of the recorded window.")
    reg = cfg.get("regime")
    if reg and {reg["x"], reg["y"]} <= set(v.columns):
        for case in cases:
            add(regime.regime_map(v, x=reg["x"], y=reg["y"], case=case),
                f"regime_{case}_{reg['x']}_{reg['y']}.png",
                f"Regime map: {waveforms.case_name(case)}",
                "Motion type over the two swept axes; hatched cells touch the stop; grey "
                "cross-hatched cells have a label that is not robust (another label at half "
                "the step or from a nudged start).")
    caption = _campbell(tables, figdir / "campbell.png")
    if caption:
        figs.append(("Campbell diagram", f"{FIG_DIR}/campbell.png", caption))
    return html_index.write_index(out, figs, v, title=tables.meta.get("sweep_title",
                                                                      "rotor-ensemble run"))


def write_parent_index(out, names: list[str]) -> Path:
    """An index of several run folders (one per sweep) under ``out``, with the count of
    motion types per case of each."""
    from ..study.store import load_run

    out = Path(out)
    parts = []
    for name in names:
        t = load_run(out / name)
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
