"""The report of a calibration folder: its figures and ``index.html``.

The index gives the best candidate (its parameter values, how narrowly the target pins each
one down, its agreement in the search and in the rerun of its study with verification),
the entries that resist, the figures of ``ensemble.figures.calibration``, and links to the
tables, the rotor file and the rerun's own report.
"""

from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from ..figures.html import CSS
from ..figures.style import save
from ..study.export import read_parquet
from .search import rank
from .spec import Calibration
from .target import agreement

FIG_DIR = "figures"


def _figures(out: Path, cal: Calibration, cand: pd.DataFrame, labels: pd.DataFrame,
             swept: str, best: dict | None, rerun) -> list[tuple[str, str, str]]:
    from ..figures import calibration as fig

    figs = []
    (out / FIG_DIR).mkdir(exist_ok=True)
    entries = int(best["entries"]) if best else int(cand["entries"].max())
    f = fig.agreement_by_parameter(cand, cal.parameters, entries,
                                   best["candidate"] if best else None)
    save(f, out / FIG_DIR / "agreement_by_parameter.png")
    solved = ", ".join(p.name for p in cal.solved)
    figs.append(("Agreement against each parameter", f"{FIG_DIR}/agreement_by_parameter.png",
                 "Clear target entries each feasible candidate matches, against the value of "
                 "each parameter (points jittered by up to 0.2 entry), coloured by wave; the "
                 "star is the best candidate."
                 + (f" Solved so that the critical speeds hold: {solved}." if solved else "")))
    ranked = rank(cand)
    if len(labels) and len(ranked):
        f = fig.entry_matrix(labels, ranked, swept)
        save(f, out / FIG_DIR / "entries_best_candidates.png")
        figs.append(("Which entries resist", f"{FIG_DIR}/entries_best_candidates.png",
                     "The best candidates (rows, best first) at every target entry (columns); "
                     "the top row is the source's label. Green: the candidate's label matches, "
                     "red: it differs, grey: the source is unclear there, the entry is not scored "
                     "and the search does not run it."))
    if rerun is not None:
        tables, rlabels = rerun
        f = fig.best_against_target(tables.variants, tables.poincare, rlabels, swept)
        save(f, out / FIG_DIR / "best_bifurcation_vs_target.png")
        figs.append(("The best candidate against the source",
                     f"{FIG_DIR}/best_bifurcation_vs_target.png",
                     "Bifurcation diagram (Poincaré samples, once a revolution) of the best "
                     "candidate's study rerun with the study's own settings, at each case's "
                     "target channel, with the source's label and the model's at every swept "
                     "value."))
    return figs


def _param_rows(cal: Calibration, best: dict, ident: dict) -> str:
    rows = []
    for p in cal.parameters:
        v = best["values"][p.name]
        val = (html.escape(str(v)) if p.categorical
               else f"{float(v) * p.display:.4g}")
        rng = (", ".join(map(str, p.choices)) if p.categorical
               else f"{p.low * p.display:.4g} … {p.high * p.display:.4g} ({p.scale})")
        how = "solved (critical speeds)" if p in cal.solved else "fitted"
        i = ident.get(p.name, {})
        if p.categorical:
            span = ", ".join(i.get("values", []))
        elif p in cal.solved:
            span = "–"
        else:
            span = (f"{i['low'] * p.display:.4g} … {i['high'] * p.display:.4g} "
                    f"({i['share']:.0%} of the range"
                    f"{'' if i['identifiable'] else '; not identifiable from this target'})")
        rows.append(f"<tr><td class=\"text\">{html.escape(p.name)}</td><td>{html.escape(p.unit)}"
                    f"</td><td>{val}</td><td class=\"text\">{rng}</td><td class=\"text\">{how}"
                    f"</td><td class=\"text\">{span}</td></tr>")
    return ("<table><thead><tr><th>parameter</th><th>unit</th><th>best</th><th>range</th>"
            "<th>how</th><th>span over the equally good candidates</th></tr></thead><tbody>"
            + "".join(rows) + "</tbody></table>")


def _agreement_line(a: pd.Series, cases) -> str:
    parts = [f"{html.escape(c)} {int(a[f'matched_{c}'])}/{int(a[f'entries_{c}'])}"
             for c in cases if f"matched_{c}" in a]
    return (f"{int(a['matched'])} of {int(a['entries'])} clear entries "
            f"({a['agreement']:.0%}): {', '.join(parts)}")


def write_calibration_report(out, cal: Calibration, summary: dict, swept: str,
                             rerun=None) -> Path:
    """Figures and ``out/index.html``; ``rerun``: (tables, labels) of the best's study."""
    out = Path(out)
    cand, _ = read_parquet(out / "candidates.parquet")
    labels = (read_parquet(out / "labels.parquet")[0] if (out / "labels.parquet").exists()
              else pd.DataFrame())
    best = None
    if "best" in summary:
        row = cand[cand["candidate"] == summary["best"]].iloc[0]
        best = {**summary, "candidate": summary["best"], "entries": row["entries"]}
    figs = _figures(out, cal, cand, labels, swept, best, rerun)
    cases = list(pd.unique(labels["case"])) if len(labels) else []
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
             f"<title>{html.escape(cal.title)}</title>\n<style>{CSS}</style>\n</head>\n<body>",
             f"<h1>{html.escape(cal.title)}</h1>",
             f"<p>{summary['candidates']} candidates, {summary['feasible']} meeting the "
             f"constraints, in {summary['wall_s']:.0f} s; study <code>"
             f"{html.escape(cal.study.name)}</code>, target <code>"
             f"{html.escape(cal.target_path.name)}</code>.</p>"]
    if best is not None:
        brow = cand[cand["candidate"] == best["candidate"]].iloc[0]
        parts.append(f"<h2>Best candidate: #{best['candidate']}</h2>"
                     f"<p>In the search: {_agreement_line(brow, cases)}.</p>")
        if "matched_robust" in summary:
            parts.append(f"<p>Verified with the study's own settings (with the other "
                         f"best candidates): {summary['matched_verified']} clear entries match, "
                         f"{summary['matched_robust']} of them with robust labels (the same at "
                         f"half the step and from a nudged start).</p>")
        if rerun is not None:
            a = agreement(rerun[1]).iloc[0]
            robust = rerun[0].variants.get("label_robust")
            note = (f"; {int(robust.sum())} of {len(robust)} labels robust (the same at half "
                    f"the step and from a nudged start)" if robust is not None else "")
            parts.append(f"<p>Its study rerun with the study's own settings: "
                         f"{_agreement_line(a, cases)}{note}. "
                         f'<a href="best/index.html">Its report</a>.</p>')
            miss = rerun[1][rerun[1]["clear"] & ~rerun[1]["match"]]
            if len(miss):
                items = "".join(f"<li>{html.escape(r['case'])} at {swept} = {r[swept]:g}: "
                                f"source {html.escape(r['motion'])}, model "
                                f"{html.escape(str(r['label']))}</li>"
                                for _, r in miss.iterrows())
                parts.append(f"<p>Entries that resist:</p><ul>{items}</ul>")
        parts.append(_param_rows(cal, best, summary.get("identifiability", {})))
        files = [f for f in ("best_rotor.toml", "best_study.toml", "candidates.parquet",
                             "labels.parquet", "verified_labels.parquet",
                             "best_labels.parquet", "calibration.toml") if (out / f).exists()]
        parts.append("<p>Files: " + ", ".join(f'<a href="{f}">{f}</a>' for f in files)
                     + ".</p>")
    parts.append('<h2 id="figures">Figures</h2>')
    for k, (name, png, caption) in enumerate(figs, start=1):
        parts.append(f'<figure id="fig{k}">\n<a href="{png}"><img src="{png}" '
                     f'alt="{html.escape(name, quote=True)}"></a>\n<figcaption><b>Figure {k}. '
                     f"{html.escape(name)}.</b> {html.escape(caption)}</figcaption>\n</figure>")
    parts.append("</body>\n</html>\n")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
