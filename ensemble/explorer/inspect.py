"""One variant of a run folder re-run alone, with its histories recorded.

Atlases run with ``record = false``: their tables hold each variant's Poincare samples
and labels, not its time history. ``inspect_variant`` takes the variant's row from the
run's variants table (its inputs: the variant parameters and any ``rotor.<key>`` values),
sets ``record``, and integrates it alone on the run's own rotor text and settings. The
engine integrates every variant on its own (a variant gives the same bits alone and in any
batch), so the re-run's Poincare samples equal the run's; ``inspect_variant`` checks that
and says so. Its tables go to ``OUT/inspect/v<id>/`` and the variant's atlas detail file
is written anew, so the page shows the orbit and waveform on reload.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from ..engine.variants import KNOWN, PASSTHROUGH, ROTOR_PREFIX
from ..model.channels import Channels
from ..study.export import provenance, write_parquet
from ..study.store import variants_file
from . import details


class InspectError(ValueError):
    """A variant that cannot be inspected; the message says which and why."""


@dataclass
class Inspection:
    variant_id: int
    folder: Path
    same_bits: bool | None  # the Poincare samples equal the run's (None: the run has none)
    detail_file: Path | None


def _row(out: Path, variant_id: int) -> tuple[pd.DataFrame, dict]:
    path = variants_file(out)
    f = pq.ParquetFile(path)
    meta = provenance(f.schema_arrow)
    v = pq.read_table(path, filters=[("variant_id", "==", int(variant_id))]).to_pandas()
    if not len(v):
        n = f.metadata.num_rows
        raise InspectError(f"--variant: {variant_id} is not a variant of {out} (variant_id "
                         f"0 ... {n - 1})")
    return v, meta


def inputs(v: pd.DataFrame) -> pd.DataFrame:
    """The columns of a variants table that the engine takes as inputs, record set."""
    keep = [c for c in v.columns if c in KNOWN or c in PASSTHROUGH
            or str(c).startswith(ROTOR_PREFIX)]
    return v[keep].assign(record=True).reset_index(drop=True)


def inspect_variant(out, variant_id: int, threads: int | None = None) -> Inspection:
    """Re-run ``variant_id`` of run folder ``out`` alone with its histories (module
    docstring)."""
    from ..study.workers import run_chunk

    out = Path(out)
    v, meta = _row(out, variant_id)
    if meta.get("continue_axis"):  # (a multi-start row carries its start in its columns)
        raise InspectError(f"{out}: a continuation run; each of its points starts where the "
                         "previous one ended, so one alone is not the run's variant")
    settings = _settings(meta, out)
    tab = run_chunk(meta["rotor_toml"], settings, inputs(v), threads)
    folder = out / details.INSPECT_DIR / f"v{int(variant_id)}"
    folder.mkdir(parents=True, exist_ok=True)
    run_meta = {**tab.meta, "inspected_from": str(out), "variant_id": int(variant_id)}
    for name in ("poincare", "peaks", "histories", "variants"):  # variants last: done-marker
        write_parquet(getattr(tab, name), folder / f"{name}.parquet", run_meta)
    same = _same_samples(out, int(variant_id), tab.poincare, Channels.of_meta(meta))
    detail = None
    if (out / "atlas.html").exists():
        detail = _rewrite_detail(out, int(variant_id), meta)
    return Inspection(int(variant_id), folder, same, detail)


NON_FINITE = {"inf": float("inf"), "-inf": float("-inf"), "nan": float("nan")}


def _settings(meta: dict, out: Path) -> dict:
    """The integration settings the run was made with (its provenance), as given to
    ``IntegrationSettings``; a run without them, or with settings this version does not
    know, cannot be re-run as it was."""
    from ..engine.integration import IntegrationSettings

    settings, text = meta.get("settings"), meta.get("rotor_toml")
    if not isinstance(settings, dict) or not text:
        raise InspectError(f"{out}: its tables carry no integration settings or rotor "
                           "file (written by another version); it cannot be re-run as it was")
    unknown = sorted(set(settings) - set(IntegrationSettings.__dataclass_fields__))
    if unknown:
        raise InspectError(f"{out}: settings {', '.join(unknown)} are unknown to this "
                           "version; the variant cannot be re-run as it was")
    # (the provenance writes non-finite floats as text)
    return {k: NON_FINITE.get(val, val) if isinstance(val, str) else val
            for k, val in settings.items()}


def _same_samples(out: Path, vid: int, again: pd.DataFrame, ch: Channels) -> bool | None:
    path = out / "poincare.parquet"
    if not path.exists():
        return None
    run = pq.read_table(path, filters=[("variant_id", "==", vid)]).to_pandas()
    if not len(run):
        return None
    cols = list(ch.poincare)
    a, b = run[cols].to_numpy(float), again[cols].to_numpy(float)
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def _rewrite_detail(out: Path, vid: int, meta: dict) -> Path:
    """The atlas detail file of ``vid``'s chunk, written anew from the run's tables and the
    inspected folders."""
    k = details.chunk_of(vid)
    lo, hi = k * details.CHUNK, (k + 1) * details.CHUNK - 1
    where = [("variant_id", ">=", lo), ("variant_id", "<=", hi)]
    read = {name: pq.read_table(out / f"{name}.parquet", filters=where).to_pandas()
            for name in ("variants", "poincare", "peaks", "histories")}
    details.write_details(out, read["variants"], iter([read["poincare"]]), read["peaks"],
                          read["histories"], Channels.of_meta(meta))
    return details.chunk_file(out, k)
