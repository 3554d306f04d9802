"""Tidy result tables of a run: one row per variant, and long tables behind them.

``analyse(results)`` labels every variant and returns :class:`Tables`:

- ``variants``: parameters, engine measures (``ensemble.engine.results``), and
  ``motion``/``period`` judged from the whole recorded state (the Poincare samples of the
  five output DOFs and their velocities), ``motion_<y rub>``/``motion_<y bearing>`` judged
  from that node's vertical displacement and velocity alone (the way the source reads its
  spectra), each with ``decided_by`` and the indicator values (``*_steady``,
  ``*_period_residual``, ``*_zero_one_K``, ``*_lyapunov_per_rev``, ``*_broadband``), the
  peak-to-peak amplitudes ``pp_<y rub>``/``pp_<y bearing>`` (m), with twins
  ``lyapunov_twin_per_rev`` (the largest Lyapunov exponent of every variant, periodic ones
  included) and, for variants with a history, the 1x amplitude (m) and phase (deg,
  x = A cos(Omega t + phase)) there;
- ``poincare``: variant_id, rev, the 10 channels (m, m/s);
- ``peaks``: spectrum peaks of recorded variants: variant_id, dof, freq_hz, amplitude_m,
  order (f / f_run), label ('1x', '1x/2', '2x+fn1', ...), snr;
- ``histories``: variant_id, t_s, the five displacements (m), F_N, F_T (N), state.

Channel names come from the rotor's node numbers (``ensemble.model.channels``): y23 for the rub
node and y26 for the pedestal bearing of the default rotor, so ``motion_y23``, ``pp_y26``,
...; the columns ``rub_node`` and ``pedestal_bearing_node`` say which is which.

Channel scales for the period tolerance come from the engine's peak-to-peak amplitudes
(velocities: Omega x that), so a channel that is ~0 at the section does not pass noise off
as aperiodic motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..analysis import chaos
from ..analysis.classify import Classification, classify_channel, classify_motion
from ..analysis.spectrum import fit_1x, spectrum_peaks
from ..engine.results import Results
from ..engine.settle import channel_scale
from ..engine.verify import compare
from ..model.channels import Channels

INDICATORS = {"steady": "steady", "period": "period_residual", "zero_one": "zero_one_K",
              "lyapunov": "lyapunov_per_rev", "spectrum": "broadband"}


TABLE_NAMES = ("variants", "poincare", "peaks", "histories")
# The peaks table's columns and types, also when it is empty (a part of a chunk without
# recorded variants must assemble with the parts that have them).
PEAK_TYPES = {"variant_id": "int64", "dof": "object", "freq_hz": "float64",
              "amplitude_m": "float64", "order": "float64", "label": "object",
              "snr": "float64"}


@dataclass
class Tables:
    variants: pd.DataFrame
    poincare: pd.DataFrame
    peaks: pd.DataFrame
    histories: pd.DataFrame
    meta: dict = field(default_factory=dict)

    @classmethod
    def concat(cls, parts: list[Tables], meta: dict | None = None) -> Tables:
        """The tables of ``parts`` one after another (rows in their order), with the first
        part's metadata updated by ``meta``."""
        out = {}
        for name in TABLE_NAMES:
            frames = [getattr(p, name) for p in parts if len(getattr(p, name))]
            out[name] = (pd.concat(frames, ignore_index=True) if frames
                         else getattr(parts[0], name))
        return cls(**out, meta={**parts[0].meta, **(meta or {})})


def _columns(prefix: str, c: Classification | None, reason: str = "") -> dict:
    """'motion' / 'motion_y23' ... and their period, decided_by and indicator columns."""
    sfx = prefix.removeprefix("motion")  # '' or '_y23'
    out = {f"{prefix}": c.motion if c else reason,
           f"period{sfx}": c.period if c else None,
           f"decided_by{sfx}": c.decided_by if c else reason}
    for name, col in INDICATORS.items():
        ind = c.indicators.get(name) if c else None
        out[f"{prefix}_{col}"] = ind.value if ind is not None else np.nan
    return out


def classify_row(row: pd.Series, samples: np.ndarray, omega: float, twin=None,
                 twin_d0=None, max_period: int = 12, nodes: bool = True,
                 channels: Channels | None = None) -> dict:
    """Labels and indicators of one variant (see the module docstring); ``nodes=False``
    labels the whole state only. The key ``_residual`` holds the repeat residual of every
    candidate period of the whole-state label (for ``ensemble.engine.verify.compare``)."""
    ch = channels or Channels.of_table(row.to_frame().T)
    node_labels = (f"motion_{ch.rub_y}", f"motion_{ch.bearing_y}")
    if bool(row.get("diverged", False)):
        out = {**_columns("motion", None, "diverged"), "_residual": None}
        if nodes:
            for prefix in node_labels:
                out.update(_columns(prefix, None, "diverged"))
        return out
    scale = channel_scale(row[ch.pp_columns].to_numpy(float), omega)
    kw = dict(max_period=max_period)
    twin_kw = {}
    if twin is not None and np.isfinite(twin).all():
        twin_kw = dict(twin_log_separation=twin + np.log(twin_d0), twin_renormalised=True,
                       twin_d0=twin_d0)
    jobs = [("motion", lambda: classify_motion(samples, channel_scale=scale, **kw, **twin_kw))]
    if nodes:  # y of the node, displacement (channel c) and velocity (c + 5)
        for prefix, c in zip(node_labels, (0, 2), strict=True):
            jobs.append((prefix, lambda c=c: classify_channel(
                samples[:, c], samples[:, c + 5], channel_scale=scale[[c, c + 5]], **kw)))
    out = {"_residual": None}
    for prefix, fn in jobs:
        try:
            c = fn()
            out.update(_columns(prefix, c))
            if prefix == "motion":
                pc = c.steady.period_check
                out["_residual"] = np.minimum(pc.residual, pc.detrended)
        except ValueError as err:  # a record too short for the indicators
            out.update(_columns(prefix, None, "transient"))
            out[f"decided_by{prefix.removeprefix('motion')}"] = f"unclassified: {err}"
    return out


def _label_all(res: Results, max_period: int, nodes: bool = True) -> list[dict]:
    t = res.table.reset_index(drop=True)
    omega_n1 = res.meta["omega_n1_rpm"] * 2 * np.pi / 60
    d0 = res.meta["settings"].get("twin_perturbation")
    labels = []
    ch = res.channels
    for k, row in t.iterrows():
        labels.append(classify_row(row, res.record(k), row.gamma * omega_n1,
                                   res.twin_record(k), d0, max_period, nodes, ch))
    return labels


def _twin_exponents(res: Results) -> np.ndarray | None:
    """The largest Lyapunov exponent per revolution of every variant from its twin
    (Benettin, ``chaos.lyapunov_from_separation``), periodic ones included (they get the
    negative exponent of their slowest decay); None without twins."""
    if res.twin_log_separation is None:
        return None
    d0 = res.meta["settings"].get("twin_perturbation")
    out = np.full(len(res.table), np.nan)
    for k in range(len(res.table)):
        twin = res.twin_record(k)
        if twin is not None and np.isfinite(twin).all() and len(twin) >= 2:
            out[k] = chaos.lyapunov_from_separation(twin + np.log(d0), is_log=True,
                                                    renormalised=True, d0=d0).per_sample
    return out


@dataclass
class CopyLabels:
    """What comparing a variant's labels (``ensemble.engine.verify.compare``) needs of one
    of its runs (``ensemble.engine.verify.RUNS``), row for row: each label's motion,
    period, decided_by and repeat residuals (``labels``), and the pp amplitudes (m) of the
    output DOFs; for the main run, the column of its variant table where the verification
    columns go (``at``)."""

    labels: list[dict]
    pp: np.ndarray
    at: int | None = None


def copy_labels(res: Results, max_period: int = 12) -> CopyLabels:
    """The whole-state labels of a verification copy's Results."""
    return CopyLabels(_label_all(res, max_period, nodes=False),
                      res.table[res.channels.pp_columns].to_numpy(float))


def verification_columns(main: CopyLabels, copies: dict[str, CopyLabels]) -> pd.DataFrame:
    """Columns of ``ensemble.engine.verify`` for the main rows, from the copies' labels."""
    cols: dict[str, list] = {"label_robust": [], "robust_note": []}
    for name, c in copies.items():
        cols[f"motion_{name}"] = [d["motion"] for d in c.labels]
        cols[f"period_{name}"] = [d["period"] for d in c.labels]
        cols[f"decided_by_{name}"] = [d["decided_by"] for d in c.labels]
    for k, m in enumerate(main.labels):
        labels = {"main": (m["motion"], m["period"], m["_residual"])}
        labels.update({name: (c.labels[k]["motion"], c.labels[k]["period"],
                              c.labels[k]["_residual"]) for name, c in copies.items()})
        ok, note = compare(labels)
        cols["label_robust"].append(ok)
        cols["robust_note"].append(note)
    out = pd.DataFrame(cols)
    for name in copies:
        out[f"period_{name}"] = pd.array(out[f"period_{name}"], dtype="Int64")
    if "half_step" in copies:
        with np.errstate(invalid="ignore", divide="ignore"):
            change = np.abs(copies["half_step"].pp / main.pp - 1)
        finite = np.isfinite(change)
        out["pp_change_half_step"] = np.where(finite.any(axis=1), np.where(
            finite, change, -np.inf).max(axis=1), np.nan)
    return out


def with_verification(tables: Tables, main: CopyLabels, copies: dict[str, CopyLabels]
                      ) -> Tables:
    """``tables`` of the main rows with the verification columns of ``copies``, where
    ``analyse`` puts them."""
    v = tables.variants
    ver = verification_columns(main, copies).set_axis(v.index)
    tables.variants = pd.concat([v.iloc[:, :main.at], ver, v.iloc[:, main.at:]], axis=1)
    return tables


def _spectra(res: Results, natural_hz, periods: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Peaks of y at the rub node and at the pedestal bearing, and their 1x fit, for every
    variant with a history.

    A periodic variant's lines all sit at multiples of 1x / period, so its peaks are named
    as such (1x/3, 2x/3, ...), not as natural-frequency combinations that may coincide with
    them (at gamma = 3, 1x/3 is fn1); aperiodic variants get the combination names too."""
    ch = res.channels
    dofs = (ch.rub_y, ch.bearing_y)
    peaks, fits = [], []
    omega_n1 = res.meta["omega_n1_rpm"] * 2 * np.pi / 60
    for vid, h in res.histories.items():
        if not np.isfinite(h[list(dofs)].to_numpy()).all():
            continue
        row = res.row(vid)
        omega = row.gamma * omega_n1
        t = h.t_s.to_numpy()
        dt = float(t[1] - t[0])
        fit = {"variant_id": vid}
        for dof in dofs:
            x = h[dof].to_numpy()
            periodic = pd.notna(periods.get(vid))
            p = spectrum_peaks(x, dt, omega / (2 * np.pi),
                               natural_hz=() if periodic else natural_hz)
            peaks.append(p.rename(columns={"amplitude": "amplitude_m"}).assign(
                variant_id=vid, dof=dof))
            one = fit_1x(x, dt, omega, t0=float(t[0]))
            fit[f"amp_1x_{dof}_m"] = one.amplitude
            fit[f"phase_1x_{dof}_deg"] = np.rad2deg(one.phase)
        fits.append(fit)
    peaks_df = (pd.concat(peaks, ignore_index=True)[list(PEAK_TYPES)] if peaks
                else pd.DataFrame(columns=list(PEAK_TYPES))).astype(PEAK_TYPES)
    fit_cols = ["variant_id"] + [f"{q}_{d}_{u}" for d in dofs
                                 for q, u in (("amp_1x", "m"), ("phase_1x", "deg"))]
    return peaks_df, pd.DataFrame(fits, columns=fit_cols)


def analyse(res: Results, max_period: int = 12, natural_hz=()) -> Tables:
    """Label every variant of ``res`` and build the tables of the module docstring."""
    tables, main = analyse_main(res, max_period, natural_hz)
    if not res.copies:
        return tables
    return with_verification(tables, main, {name: copy_labels(r, max_period)
                                            for name, r in res.copies.items()})


def analyse_main(res: Results, max_period: int = 12, natural_hz=()
                 ) -> tuple[Tables, CopyLabels]:
    """The tables of ``res``'s rows without the verification columns, and their labels
    for them (``with_verification``)."""
    t = res.table.reset_index(drop=True)
    labels = _label_all(res, max_period)
    lab = pd.DataFrame([{k: v for k, v in d.items() if k != "_residual"} for d in labels])
    ch = res.channels
    for col in ("period", f"period_{ch.rub_y}", f"period_{ch.bearing_y}"):
        lab[col] = pd.array(lab[col], dtype="Int64")
    variants = pd.concat([t, lab], axis=1)
    main = CopyLabels(labels, t[ch.pp_columns].to_numpy(float), at=variants.shape[1])
    twin = _twin_exponents(res)
    if twin is not None:
        variants["lyapunov_twin_per_rev"] = twin
    for dof in (ch.rub_y, ch.bearing_y):
        variants[f"pp_{dof}"] = variants[f"pp_{dof}_m"]
    variants["gap_um"] = variants["gap"] * 1e6
    peaks, fits = _spectra(res, natural_hz, dict(zip(variants.variant_id, variants.period,
                                                     strict=True)))
    variants = variants.merge(fits, on="variant_id", how="left")
    histories = (pd.concat([h.assign(variant_id=vid) for vid, h in res.histories.items()],
                           ignore_index=True) if res.histories else
                 pd.DataFrame(columns=["variant_id", "t_s"]))
    if len(histories):
        histories = histories[["variant_id"] + [c for c in histories if c != "variant_id"]]
    return Tables(variants, res.poincare_frame(), peaks, histories, dict(res.meta)), main
