"""The per-variant data of the atlas page, in small script files it loads on demand.

    OUT/atlas_data/c00012.js   rotorAtlasData(12, {"768": {...}, "769": {...}, ...});

File k holds the variants with ``variant_id // CHUNK == k``. A script file, not JSON, so
that a page opened from ``file://`` can load it (a browser refuses ``fetch`` of a local
file, not a ``<script src>``). Each variant's entry, from the run's own tables:

- ``poincare``: once-per-revolution samples at the rub node, y and z (µm) and y' (mm/s);
- ``peaks``: the labelled spectrum peaks (order f/f_run, amplitude µm, label, DOF);
- ``history`` (recorded variants, or after ``rotor-ensemble inspect``): the last
  ``HISTORY_REVS`` revolutions of y and z at the rub node (µm), the normal contact force
  F_N (N) and the contact state, at most ``PER_REV`` samples a revolution, and the
  amplitude spectrum of y over the whole record (µm against f/f_run, up to
  ``SPECTRUM_ORDERS``).

Arrays travel as base64 of little-endian floats: float64 for the history (the page holds
the table's values to the last bit, after the scaling to µm), float32 for the Poincare
samples and the spectrum (seven digits, far below what a plot resolves).
"""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from ..analysis.spectrum import amplitude_spectrum
from ..model.channels import Channels
from ..study.export import write_atomic

DATA_DIR = "atlas_data"
CHUNK = 64
HISTORY_REVS = 8
PER_REV = 256
SPECTRUM_ORDERS = 5.0
INSPECT_DIR = "inspect"
UM, MM_S = 1e6, 1e3  # m -> µm, m/s -> mm/s


def b64(values, dtype: str) -> str:
    """Little-endian base64 of ``values`` as ``dtype`` ('<f8' or '<f4')."""
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode()


def chunk_of(variant_id: int) -> int:
    return int(variant_id) // CHUNK


def chunk_file(out, k: int) -> Path:
    return Path(out) / DATA_DIR / f"c{k:05d}.js"


def history_part(h: pd.DataFrame, speed_rpm: float, ch: Channels) -> dict:
    """The last ``HISTORY_REVS`` revolutions of a variant's history (time in revolutions
    from the start of that stretch) and its spectrum of y at the rub node."""
    t = h["t_s"].to_numpy(float)
    f_run = speed_rpm / 60.0
    revs = t * f_run
    keep = revs >= revs[-1] - HISTORY_REVS
    per_rev = keep.sum() / HISTORY_REVS
    stride = max(1, int(np.ceil(per_rev / PER_REV)))
    idx = np.flatnonzero(keep)[::stride]
    y = h[ch.rub_y].to_numpy(float)
    part = {"t_s": b64(t[idx], "<f8"), "rev": b64(revs[idx] - revs[idx][0], "<f8"),
            "y": b64(y[idx] * UM, "<f8"), "z": b64(h[ch.rub_z].to_numpy(float)[idx] * UM, "<f8"),
            "F_N": b64(h["F_N"].to_numpy(float)[idx], "<f8") if "F_N" in h else None,
            "state": b64(h["state"].astype(float).to_numpy()[idx], "<f8")
            if "state" in h else None}
    if len(y) >= 8 and np.isfinite(y).all():
        s = amplitude_spectrum(y, float(np.median(np.diff(t))))
        band = s.freq_hz <= SPECTRUM_ORDERS * f_run
        part["spectrum"] = {"order": b64(s.freq_hz[band] / f_run, "<f4"),
                            "amp": b64(s.amplitude[band] * UM, "<f4")}
    return part


def variant_entry(variant_id: int, samples: tuple, peaks: pd.DataFrame | None,  # noqa: PLR0913
                  h: pd.DataFrame | None, speed_rpm: float, ch: Channels,
                  source: str = "run") -> dict:
    """One variant's entry (module docstring); ``samples``: its Poincare y, z (µm) and y'
    (mm/s) at the rub node as float32 arrays. (Many arguments on purpose: a variant's
    parts from the tables it is looked up in.)"""
    y, z, vy = samples
    entry = {"variant_id": int(variant_id), "n_poincare": len(y),
             "poincare": {"y": b64(y, "<f4"), "z": b64(z, "<f4"), "vy": b64(vy, "<f4")},
             "peaks": [] if peaks is None else
             [[float(r.order), float(r.amplitude_m) * UM, str(r.label), str(r.dof)]
              for r in peaks.itertuples() if r.dof in (ch.rub_y, ch.bearing_y)],
             "history": None, "history_source": None}
    if h is not None and len(h):
        entry["history"] = history_part(h, speed_rpm, ch)
        entry["history_source"] = source
    return entry


def write_chunk(out, k: int, entries: dict[int, dict]) -> Path:
    """Write detail file k (atomically: a page open beside a re-run never reads half)."""
    path = chunk_file(out, k)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = f"rotorAtlasData({k}, {json.dumps({str(i): e for i, e in entries.items()})});\n"
    write_atomic(path, lambda tmp: tmp.write_text(text))
    return path


def read_chunk(out, k: int) -> dict:
    """The entries of detail file k, by variant_id (as text, as the page keys them)."""
    text = chunk_file(out, k).read_text()
    return json.loads(text[text.index(",") + 1:text.rindex(")")])


def inspected(out) -> dict[int, Path]:
    """The variants re-run by ``rotor-ensemble inspect``: variant_id -> their folder."""
    root = Path(out) / INSPECT_DIR
    found = {}
    for d in sorted(root.glob("v*")) if root.is_dir() else []:
        if d.name[1:].isdigit() and (d / "variants.parquet").exists():
            found[int(d.name[1:])] = d
    return found


def _by_variant(table: pd.DataFrame) -> dict[int, pd.DataFrame]:
    if not len(table):
        return {}
    return {int(k): g for k, g in table.groupby("variant_id", sort=False)}


def _inspected_tables(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    from ..study.export import read_parquet

    return read_parquet(folder / "histories.parquet")[0], read_parquet(folder / "peaks.parquet")[0]


def write_details(out, variants: pd.DataFrame, poincare: Iterator[pd.DataFrame],
                  peaks: pd.DataFrame, histories: pd.DataFrame, ch: Channels) -> int:
    """Write the detail file of every variant of ``variants``: ``poincare`` comes in parts
    ordered by variant (a run too large to hold streams its table a chunk at a time; a
    variant may span two parts); a file is written once every part that can hold its
    variants has come. Returns the number of files."""
    speed = dict(zip(variants["variant_id"].to_numpy(np.int64).tolist(),
                     variants["speed_rpm"].to_numpy(float).tolist(), strict=True))
    members: dict[int, list[int]] = {}
    for vid in sorted(speed):
        members.setdefault(chunk_of(vid), []).append(vid)
    peaks_of, hist_of = _by_variant(peaks), _by_variant(histories)
    extra = inspected(out)
    samples: dict[int, list[tuple]] = {}  # variant -> its parts' (y, z, vy)
    written = 0

    def entry(vid: int) -> dict:
        parts = samples.pop(vid, [])
        yzv = tuple(np.concatenate([p[c] for p in parts]) if parts
                    else np.zeros(0, dtype="<f4") for c in range(3))
        h, pk, source = hist_of.get(vid), peaks_of.get(vid), "run"
        if (h is None or not len(h)) and vid in extra:
            h, pk = _inspected_tables(extra[vid])
            source = "inspect"
        return variant_entry(vid, yzv, pk, h, speed[vid], ch, source)

    def flush(below: float) -> None:
        nonlocal written
        for k in sorted(kk for kk in members if kk < below):
            write_chunk(out, k, {vid: entry(vid) for vid in members.pop(k)})
            written += 1

    for part in poincare:
        if not len(part):
            continue
        part = part.sort_values("variant_id", kind="stable")
        vid = part["variant_id"].to_numpy(np.int64)
        cols = tuple(c.astype("<f4") for c in (
            part[ch.rub_y].to_numpy(float) * UM, part[ch.rub_z].to_numpy(float) * UM,
            part[f"v_{ch.rub_y}"].to_numpy(float) * MM_S))
        ids, first = np.unique(vid, return_index=True)
        last = np.r_[first[1:], len(vid)]
        for i, a, b in zip(ids.tolist(), first.tolist(), last.tolist(), strict=True):
            if i in speed:
                samples.setdefault(i, []).append(tuple(c[a:b] for c in cols))
        flush(chunk_of(int(ids[-1])))  # the last variant's file may go on in the next part
    flush(np.inf)
    return written


def poincare_parts(out, tables) -> Iterator[pd.DataFrame]:
    """The Poincare table of a run in parts: the tables' own when held, else the assembled
    file a row group (a chunk of the run) at a time."""
    if not tables.meta.get("variants_only"):
        yield tables.poincare
        return
    f = pq.ParquetFile(Path(out) / "poincare.parquet")
    ch = Channels.of_meta(tables.meta)
    cols = ["variant_id", ch.rub_y, ch.rub_z, f"v_{ch.rub_y}"]
    for g in range(f.num_row_groups):
        yield f.read_row_group(g, columns=cols).to_pandas()
