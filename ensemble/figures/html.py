"""A static ``index.html`` for a study: every figure with its caption, and the motion table.

Plain HTML with inline CSS, no JavaScript; images are linked relative to the index, so the
folder can be moved or zipped as a whole.
"""

from __future__ import annotations

import html
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .regime import MOTION_COLOURS, motion_category

SWEEPS = ("gamma", "speed_rpm", "kappa", "k_b1", "c_b1", "delta_1", "gap", "mu",
          "unbalance_scale")
TAIL = ("motion", "period", "label_robust", "motion_half_step", "motion_perturbed",
        "transient_revs", "rub_contact", "contact_fraction", "impacts_per_rev",
        "max_normal_force_N", "liftoff_fraction", "base_contacts_per_rev", "diverged")
HEADERS = {"variant_id": "id", "rub_contact": "touches stop", "gamma": "γ",
           "label_robust": "label robust", "motion_half_step": "at half the step",
           "motion_perturbed": "from a nudged start",
           "transient_revs": "revolutions to settle",
           "speed_rpm": "speed (r/min)", "kappa": "κ",
           "k_b1": "k<sub>b1</sub> (N/m)", "c_b1": "c<sub>b1</sub> (N s/m)",
           "delta_1": "δ<sub>1</sub> (mm)", "gap": "g<sub>0</sub> (µm)", "mu": "μ",
           "contact_fraction": "rub contact (% of time)",
           "impacts_per_rev": "impacts / rev", "max_normal_force_N": "max F<sub>N</sub> (N)",
           "liftoff_fraction": "pedestal lifted (% of time)",
           "base_contacts_per_rev": "base landings / rev"}
PERCENT = ("contact_fraction", "liftoff_fraction")
SCALE = {"delta_1": 1e3, "gap": 1e6, "contact_fraction": 100.0, "liftoff_fraction": 100.0}

CSS = """
body { font-family: Helvetica, Arial, sans-serif; max-width: 1100px; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; }
figure { margin: 1.5em 0; padding: 0.8em; border: 1px solid #ddd; border-radius: 4px; }
figure img { max-width: 100%; height: auto; display: block; margin: 0 auto; }
figcaption { font-size: 0.92em; color: #444; margin-top: 0.5em; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 2px 7px; text-align: right; }
th { background: #f2f2f2; position: sticky; top: 0; }
td.text { text-align: left; }
span.swatch { display: inline-block; width: 0.8em; height: 0.8em; margin-right: 0.3em;
              border: 1px solid #888; vertical-align: middle; }
nav a { margin-right: 1em; }
"""


def default_columns(variants: pd.DataFrame) -> list[str]:
    """variant_id, case, the swept columns that vary, then motion and the measures present."""
    cols = [c for c in ("variant_id", "case") if c in variants]
    cols += [c for c in SWEEPS if c in variants and variants[c].nunique(dropna=False) > 1]
    return cols + [c for c in TAIL if c in variants]


TABLE_ROWS = 20_000  # the most variants the index lists one by one (else: counts by case)


def counts_html(variants: pd.DataFrame) -> str:
    """Variants per case (rows) and motion type (columns), with the motion colours: the
    index's table of a run too large to list one by one."""
    cases = variants["case"] if "case" in variants else pd.Series("", index=variants.index)
    counts = pd.crosstab(cases.astype(str), variants["motion"].astype(str))
    head = "<th>case</th>" + "".join(
        _cell("motion", m).replace("<td", "<th", 1).replace("</td>", "</th>")
        for m in counts.columns)
    rows = [f'<tr><td class="text">{html.escape(c)}</td>'
            + "".join(f"<td>{n}</td>" for n in counts.loc[c]) + "</tr>"
            for c in counts.index]
    return (f'<table id="counts">\n<thead><tr>{head}</tr></thead>\n<tbody>\n'
            + "\n".join(rows) + "\n</tbody>\n</table>")


def _cell(col: str, value) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "<td>–</td>"
    if col == "motion":
        cat = motion_category(value)
        colour = MOTION_COLOURS.get(cat, "#ffffff") if cat else "#ffffff"
        return (f'<td class="text"><span class="swatch" style="background:{colour}"></span>'
                f"{html.escape(str(value))}</td>")
    if isinstance(value, (bool, np.bool_)):
        return f"<td>{'yes' if value else 'no'}</td>"
    if isinstance(value, (int, float, np.number)):
        x = float(value) * SCALE.get(col, 1.0)
        if math.isinf(x):
            return "<td>∞</td>"
        if col in ("variant_id", "period") and x == int(x):
            return f"<td>{int(x)}</td>"
        return f"<td>{x:.1f}</td>" if col in PERCENT else f"<td>{x:.4g}</td>"
    return f'<td class="text">{html.escape(str(value))}</td>'


def table_html(variants: pd.DataFrame, columns=None) -> str:
    """The variants as an HTML table (units in the headers; fractions in %)."""
    cols = list(columns) if columns is not None else default_columns(variants)
    head = "".join(f"<th>{HEADERS.get(c, html.escape(c))}</th>" for c in cols)
    rows = []
    for rec in variants[cols].itertuples(index=False):
        rows.append("<tr>" + "".join(_cell(c, v) for c, v in zip(cols, rec, strict=True))
                    + "</tr>")
    return (f'<table id="variants">\n<thead><tr>{head}</tr></thead>\n<tbody>\n'
            + "\n".join(rows) + "\n</tbody>\n</table>")


def _link(out_dir: Path, png) -> str:
    """Relative link from the index to the figure (a bare name stays as it is)."""
    p = Path(png)
    if p.is_absolute():
        p = Path(os.path.relpath(p, out_dir))
    return "/".join(p.parts)


def write_index(out_dir, figures, variants: pd.DataFrame, columns=None,  # noqa: PLR0913
                title: str = "Rub-looseness ensemble: figures and motion types",
                links=()) -> Path:
    """Write ``out_dir/index.html``: each (title, png_filename, caption) of ``figures`` as a
    captioned figure, then the table of ``variants`` (``columns``: default
    :func:`default_columns`; past ``TABLE_ROWS`` variants their counts by case and motion
    type, :func:`counts_html`); ``links``: (href, text) pairs of other pages of the run
    (the interactive atlas), at the top. Returns the path of the index."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
             f"<title>{html.escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>",
             f"<h1>{html.escape(title)}</h1>",
             '<nav><a href="#figures">Figures</a><a href="#table">Motion types</a>'
             + "".join(f'<a href="{html.escape(h, quote=True)}"><b>{html.escape(t)}</b></a>'
                       for h, t in links) + "</nav>",
             '<h2 id="figures">Figures</h2>']
    for k, (name, png, caption) in enumerate(figures, start=1):
        src = html.escape(_link(out, png), quote=True)
        parts.append(f'<figure id="fig{k}">\n<a href="{src}"><img src="{src}" '
                     f'alt="{html.escape(name, quote=True)}"></a>\n<figcaption><b>Figure {k}. '
                     f"{html.escape(name)}.</b> {html.escape(caption)}</figcaption>\n</figure>")
    counts = variants["motion"].value_counts() if "motion" in variants else pd.Series()
    summary = ", ".join(f"{html.escape(str(m))}: {n}" for m, n in counts.items() if n)
    listed = len(variants) <= TABLE_ROWS or "motion" not in variants
    parts += ['<h2 id="table">Motion types</h2>',
              f"<p>{len(variants)} variants{'; ' + summary if summary else ''}.</p>"]
    if listed:
        parts.append(table_html(variants, columns))
    else:
        parts += [f"<p>Variants by case and motion type (more than {TABLE_ROWS:,} variants: "
                  "each one is a row of <code>variants.parquet</code>).</p>",
                  counts_html(variants)]
    parts.append("</body>\n</html>\n")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
