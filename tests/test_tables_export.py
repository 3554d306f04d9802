"""Result tables on real engine output: labels explained by indicators, spectra, exports."""

import csv
import math

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from ensemble.engine.integration import IntegrationSettings
from ensemble.study.export import read_parquet, write_csv, write_parquet
from ensemble.study.tables import analyse

REQUIRED = ["variant_id", "case", "gamma", "speed_rpm", "kappa", "k_b1", "c_b1", "delta_1",
            "gap", "mu", "motion", "period", "rub_contact", "contact_fraction",
            "liftoff_fraction", "pp_y23", "pp_y26", "motion_y23", "motion_y26"]


@pytest.fixture(scope="module")
def tables(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    ens = Ensemble(settings=IntegrationSettings(record_revs=128))
    df = pd.DataFrame({"gamma": [2.0, 3.0, 3.5, 0.5], "record": True,
                       "case": ["rub", "looseness", "looseness", "healthy"]})
    return analyse(ens.run(df), natural_hz=(27.95, 107.09))


def test_required_columns_and_types(tables):
    v = tables.variants
    assert all(c in v.columns for c in REQUIRED)
    assert str(v.period.dtype) == "Int64" and v.rub_contact.dtype == bool
    assert set(v.case) == {"rub", "looseness", "healthy"}


def test_labels_are_explained_by_their_indicators(tables):
    v = tables.variants
    assert v.motion.tolist() == ["P1", "P3", "P4", "P1"]  # the source's speed study values
    for _, r in v.iterrows():
        p = int(r.motion[1:])
        assert r.period == p and r.motion_period_residual < 1e-3  # repeats within rtol
        assert r.decided_by.startswith(f"period detection (P{p}")


def test_spectra_agree_with_labels(tables):
    pk, v = tables.peaks, tables.variants.set_index("variant_id")
    for vid, row in v.iterrows():
        p = pk[(pk.variant_id == vid) & (pk.dof == "y23")]
        strongest = p.sort_values("amplitude_m").iloc[-1]
        assert strongest.label == "1x"
        # A period-n orbit has lines at multiples of 1x/n and nowhere else (within 1 %).
        n = int(row.period)
        strong = p[p.amplitude_m > 1e-3 * strongest.amplitude_m]
        assert np.allclose(strong.order * n, np.round(strong.order * n), atol=0.01 * n)
        if n > 1:  # and the subharmonic line is there, named as such (at gamma = 3 it
            # coincides with fn1: a periodic orbit's lines are named as multiples of 1x/n)
            assert (np.abs(strong.order - 1 / n) < 0.01).any()
            assert f"1x/{n}" in set(strong.label)
        # The 1x line's amplitude is the least-squares 1x amplitude.
        assert strongest.amplitude_m == pytest.approx(row.amp_1x_y23_m, rel=0.01)


def test_parquet_round_trip_with_metadata(tables, tmp_path):
    path = write_parquet(tables.variants, tmp_path / "variants.parquet", tables.meta)
    back, meta = read_parquet(path)
    pd.testing.assert_frame_equal(back, tables.variants)
    assert meta["package_version"] and "[material]" in meta["rotor_toml"]
    assert meta["settings"]["record_revs"] == 128 and "no gravity" in meta["reading"]
    # pyarrow alone sees the same schema and the metadata key.
    schema = pq.read_schema(path)
    assert b"rotor_ensemble" in schema.metadata and schema.field("period").type == "int64"
    # Text columns dictionary-encoded, numbers plain (ensemble.study.export.dictionary_columns)
    group = pq.ParquetFile(path).metadata.row_group(0)
    encodings = {group.column(i).path_in_schema: group.column(i).encodings
                 for i in range(group.num_columns)}
    assert "RLE_DICTIONARY" in encodings["case"] and "RLE_DICTIONARY" in encodings["motion"]
    assert not any("DICTIONARY" in e for e in encodings["gamma"] + encodings["pp_y23"])


def test_csv_reads_without_type_surprises(tables, tmp_path):
    path = write_csv(tables.variants, tmp_path / "variants.csv", tables.meta)
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(tables.variants)
    for col in ["gamma", "gap", "contact_fraction", "pp_y23", "k_b1"]:
        assert all(math.isfinite(float(r[col])) for r in rows)  # plain numbers
    assert {r["rub_contact"] for r in rows} <= {"true", "false"}
    assert all(r["delta_1"] == "" and r["delta_1_is_inf"] == "true" for r in rows)
    assert {r["period"] for r in rows} == {"1", "3", "4"}  # integers, not 1.0
    back = pd.read_csv(path)
    assert back.gamma.dtype == float and back.motion.tolist() == tables.variants.motion.tolist()
    assert (tmp_path / "variants.csv.meta.json").exists()


def test_the_peaks_table_has_its_types_also_when_empty(tables, taichi_cpu):
    """A part of a chunk without recorded variants (or without peaks) assembles with the
    parts that have them: its empty peaks table carries the same column types."""
    from ensemble.engine.driver import Ensemble
    from ensemble.study.tables import PEAK_TYPES

    ens = Ensemble(settings=IntegrationSettings(transient_revs=4, record_revs=4))
    empty = analyse(ens.run(pd.DataFrame({"gamma": [1.0], "case": ["rub"]}))).peaks
    assert len(empty) == 0
    assert {c: str(t) for c, t in empty.dtypes.items()} == PEAK_TYPES
    assert {c: str(t) for c, t in tables.peaks.dtypes.items()} == PEAK_TYPES
