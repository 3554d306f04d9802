"""The calibration loop: waves of candidates, each run as one ensemble, scored on the target.

    OUT/candidates.parquet   one row a candidate: wave, parameter values, critical speeds and
                             their residuals, feasible, agreement (in all and per case), its
                             label at every target entry
    OUT/labels.parquet       one row a (candidate, target entry): target, label, match
    OUT/verified_labels.parquet   the same for the verified best, with ``robust``
    OUT/waves/wNN/           each wave's run folder (chunked, resumable: ensemble.study.store)
    OUT/checks.json          the candidates' constraint checks, reused by a resumed run
    OUT/best_rotor.toml      the best candidate as a rotor file
    OUT/best_study.toml      the study on it (its variant-column parameters in [fixed])
    OUT/best/                that study rerun with the study's own settings (verification)

Wave 0 is the space-filling design (Latin hypercube, Sobol or random over the unit cube of
the fitted parameters, through ``ensemble.analysis.design``). Each refinement round samples
``refine.n`` candidates in boxes around the ``refine.around`` best so far (a Latin
hypercube in each box of half-width ``width x shrink^(round - 1)`` of every range, clipped
to it). A candidate ranks by matched clear entries, then by fewer ``transient`` or
``diverged`` labels, then by its number (the earlier first), so the ranking is the same in
every run. Last, the ``refine.verify`` best are rerun with the study's own settings (its
verification copies at half the step and from a nudged start, ``ensemble.engine.verify``),
every target entry included (``waves/verify``, ``verified_labels.parquet``); from then on
the verified rank first, by their robust matches (a match whose label survives both copies:
a label is a claim), then as above. Every step is a function of the file and of the waves
before it, so a run stopped at any point and started again recomputes the same candidates,
finds their chunks written and goes on where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.design import Design, Range
from ..engine.integration import IntegrationSettings
from ..model.rotor_file import load_rotor
from ..model.rotor_keys import dumps, rotor_table, with_values
from ..study.export import write_atomic, write_parquet
from ..study.grid import TableGrid
from ..study.sweep import Sweep
from .candidates import Check, check, resolve
from .spec import Calibration, CalibrationError
from .target import agreement, entry_name, read_target, run_labels

CANDIDATE = "tag_candidate"  # the variant column that names a row's candidate
# A fitted parameter whose equally good candidates span more than this share of its range
# (unit coordinates) is reported as not identifiable from the target.
IDENTIFIABLE_SHARE = 0.5
UNSETTLED = ("transient", "diverged")


def swept_axis(cal: Calibration) -> str:
    """The study axis the target is read along: the first axis the target table names."""
    axes = list(cal.study.axes)
    head = pd.read_csv(cal.target_path, comment="#", nrows=0, skipinitialspace=True)
    named = [a for a in axes if a in head.columns]
    if not named:
        raise CalibrationError(f"[target].file: no column names an axis of the study "
                               f"({', '.join(axes)})")
    return named[0]


def study_rows(cal: Calibration, target: pd.DataFrame, swept: str,
               unclear: bool = False) -> pd.DataFrame:
    """The study's rows that a clear target entry reads (without histories): an unclear
    entry is never scored, so the search skips it; the verified best (``unclear``) and the
    rerun have them all."""
    rows = cal.study.variants.drop(columns="variant_id")
    clear = target if unclear else target[target["clear"]]
    key = set(zip(clear["case"], np.round(clear[swept].astype(float), 9), strict=True))
    keep = [(c, round(float(x), 9)) in key for c, x in zip(rows["case"], rows[swept],
                                                            strict=True)]
    rows = rows[keep].reset_index(drop=True)
    if not len(rows):
        raise CalibrationError("[target]: no entry matches a row of the study")
    rows["record"] = False
    return rows


def candidate_settings(cal: Calibration) -> IntegrationSettings:
    return dataclasses.replace(cal.study.settings, **cal.settings)


def _design_units(cal: Calibration) -> np.ndarray:
    """Wave 0: the design over the unit cube of the fitted parameters."""
    d = cal.design
    ranges = tuple(Range(p.name, 0.0, 1.0) for p in cal.free)
    x = Design(d["method"], d["n"], d["seed"], ranges).sample()
    return x[[p.name for p in cal.free]].to_numpy(float)


def _refine_units(cal: Calibration, best: np.ndarray, r: int) -> np.ndarray:
    """Round r: a Latin hypercube in the box around each of the best (unit coordinates)."""
    ref = cal.refine
    half = ref.width * ref.shrink ** (r - 1)
    per = np.full(len(best), ref.n // len(best))
    per[: ref.n % len(best)] += 1
    out = []
    for k, (centre, m) in enumerate(zip(best, per, strict=True)):
        if not m:
            continue
        lo, hi = np.clip(centre - half, 0, 1), np.clip(centre + half, 0, 1)
        ranges = tuple(Range(p.name, float(a), float(b) if b > a else float(a) + 1e-12)
                       for p, a, b in zip(cal.free, lo, hi, strict=True))
        x = Design("lhs" if m > 1 else "random", int(m), cal.design["seed"] + 1000 * r + k,
                   ranges).sample()
        out.append(x[[p.name for p in cal.free]].to_numpy(float))
    return np.vstack(out)


class Calibrator:
    """One calibration into ``out`` (module docstring)."""

    def __init__(self, cal: Calibration, out, workers=None, dask=None, progress=True,
                 threads=None):
        self.cal, self.out = cal, Path(out)
        self.run_kw = dict(workers=workers, dask=dask, progress=progress, threads=threads)
        self.progress = progress
        self.base = rotor_table(load_rotor(cal.rotor))
        self.swept = swept_axis(cal)
        self.target = read_target(cal.target_path, self.swept)
        self.rows = study_rows(cal, self.target, self.swept)
        self.settings = candidate_settings(cal)
        self.candidates = pd.DataFrame()
        self.labels = pd.DataFrame()
        self.verified: pd.DataFrame | None = None
        self._checks_file = self.out / "checks.json"
        self._checks = self._read_checks()

    def _read_checks(self) -> dict:
        """Constraint checks of an earlier run of the same calibration file and rotor."""
        try:
            held = json.loads(self._checks_file.read_text())
        except (OSError, ValueError):
            return {}
        same = held.get("checked") == self._checked_by() and held.get("rotor") == self.base
        return held.get("checks", {}) if same else {}

    def _checked_by(self) -> str:
        """What a constraint check depends on besides the rotor: parameters, constraint."""
        return json.dumps([[dataclasses.asdict(p) for p in self.cal.parameters],
                           dataclasses.asdict(self.cal.constraints) if self.cal.constraints
                           else None], default=_plain)

    def _write_checks(self) -> None:
        text = json.dumps({"checked": self._checked_by(), "rotor": self.base,
                           "checks": self._checks}, default=_plain)
        write_atomic(self._checks_file, lambda tmp: tmp.write_text(text))

    def say(self, text: str) -> None:
        if self.progress:
            print(text, flush=True)

    # -- candidates -----------------------------------------------------------------------
    def _checked(self, values: dict):
        """``check`` of the fitted ``values``, or its result from an earlier run of this
        calibration (``checks.json``: the constraint solve is the costly part of a
        resumed run's set-up)."""
        key = json.dumps({k: _plain(v) for k, v in values.items()}, sort_keys=True)
        if key not in self._checks:
            c = check(self.cal, self.base, values)
            self._checks[key] = dataclasses.asdict(c)
        return Check(**self._checks[key])

    def _new(self, units: np.ndarray, wave: int) -> pd.DataFrame:
        """Candidates at unit coordinates ``units`` (of the fitted parameters), checked."""
        first = len(self.candidates)
        recs = []
        for j, u in enumerate(units):
            values = {p.name: p.from_unit(x) for p, x in zip(self.cal.free, u, strict=True)}
            c = self._checked(values)
            rec = {"candidate": first + j, "wave": wave}
            rec.update({p.name: c.values.get(p.name) for p in self.cal.parameters})
            for i, (rpm, res) in enumerate(zip(c.rpm, c.residuals, strict=True), start=1):
                rec[f"critical_speed_{i}_rpm"] = rpm
                rec[f"critical_speed_{i}_residual"] = res
            rec.update(feasible=c.feasible, note=c.note)
            recs.append(rec)
        return pd.DataFrame(recs)

    def _rows_of(self, cands: pd.DataFrame, rows: pd.DataFrame | None = None) -> pd.DataFrame:
        """The study rows (default: the search's) of every feasible candidate, with its
        rotor values and columns."""
        parts = []
        for _, c in cands[cands["feasible"]].iterrows():
            res = resolve(self.cal, self.base, {p.name: c[p.name] for p in self.cal.parameters})
            part = (self.rows if rows is None else rows).copy()
            for k, v in res.rotor.items():
                part[f"rotor.{k}"] = v
            for k, v in res.columns.items():
                part[k] = v
            part[CANDIDATE] = int(c["candidate"])
            parts.append(part)
        return pd.concat(parts, ignore_index=True)

    def _wave_sweep(self, rows: pd.DataFrame, name: str, settings=None) -> Sweep:
        st = self.cal.study
        header = (f"# {name} of the calibration {self.cal.name}: "
                  f"{rows[CANDIDATE].nunique()} candidates, {len(rows)} rows\n")
        return Sweep(f"{self.cal.name}_{name.replace(' ', '_')}", f"{self.cal.title}: {name}",
                     self.cal.rotor, settings or self.settings, TableGrid(rows), st.axes,
                     self.cal.chunk_size, {}, self.cal.source, header + self.cal.text)

    def _labels_of(self, rows: pd.DataFrame, name: str, folder: str,
                   settings=None) -> pd.DataFrame:
        """Run the candidates' ``rows`` as one sweep into ``waves/<folder>`` (``settings``:
        default the candidates') and return their labels at every target entry."""
        from ..study.runner import run_sweep
        from ..study.summary import print_summary

        out = self.out / "waves" / folder
        tables, summary = run_sweep(self._wave_sweep(rows, name, settings), out,
                                    **self.run_kw)
        if self.progress:
            print_summary(summary, out)
        labels = run_labels(tables.variants, self.target, self.swept, by=[CANDIDATE])
        return labels.rename(columns={CANDIDATE: "candidate"})

    def _run_wave(self, cands: pd.DataFrame, wave: int) -> None:
        feasible = cands[cands["feasible"]]
        kind = "design" if wave == 0 else f"refinement round {wave}"
        self.say(f"wave {wave} ({kind}): {len(cands)} candidates, {len(feasible)} meet the "
                 f"constraints")
        if len(feasible):
            labels = self._labels_of(self._rows_of(cands), f"wave {wave}", f"w{wave:02d}")
            self.labels = pd.concat([self.labels, labels], ignore_index=True)
        self.candidates = pd.concat([self.candidates, cands], ignore_index=True)
        self._score()
        self._write_tables()
        self._write_checks()

    def _score(self) -> None:
        c = self.candidates.drop(columns=[x for x in self.candidates
                                          if x.startswith(("matched", "entries", "agreement",
                                                           "label_", "unsettled"))])
        if len(self.labels):
            a = agreement(self.labels, by=["candidate"])
            lab = self.labels.assign(col=[entry_name(r.case, self.swept, r[self.swept])
                                          for _, r in self.labels.iterrows()])
            wide = lab.pivot(index="candidate", columns="col", values="label")
            wide = wide[[entry_name(r.case, self.swept, r[self.swept])
                         for _, r in self.target.iterrows()]]
            unsettled = self.labels.groupby("candidate")["label"].agg(
                lambda s: int(s.isin(UNSETTLED).sum())).rename("unsettled")
            c = c.merge(a, on="candidate", how="left").merge(unsettled, on="candidate",
                                                              how="left")
            c = c.merge(wide.reset_index(), on="candidate", how="left")
        self.candidates = c

    def _verify_best(self, k: int) -> None:
        """The k best rerun with the study's own settings (its verification), every target
        entry: their robust matches decide the best (module docstring)."""
        top = self.ranked().head(k)
        self.say(f"verification: the {len(top)} best candidates with the study's own settings")
        rows = self._rows_of(top, study_rows(self.cal, self.target, self.swept, unclear=True))
        self.verified = self._labels_of(rows, "verification", "verify",
                                        self.cal.study.settings)
        a = agreement(self.verified, by=["candidate"]).set_index("candidate")
        c = self.candidates.drop(columns=[x for x in ("verified", "matched_verified",
                                                      "matched_robust") if x in self.candidates])
        c["verified"] = c["candidate"].isin(a.index)
        c["matched_verified"] = c["candidate"].map(a["matched"])
        c["matched_robust"] = c["candidate"].map(a.get("matched_robust", a["matched"]))
        self.candidates = c
        self._write_tables()

    def ranked(self) -> pd.DataFrame:
        """The feasible, scored candidates, best first (:func:`rank`)."""
        return rank(self.candidates)

    def _write_tables(self) -> None:
        meta = {"calibration": self.cal.name, "calibration_toml": self.cal.text,
                "swept": self.swept, "parameters": [dataclasses.asdict(p)
                                                    for p in self.cal.parameters]}
        write_parquet(self.candidates, self.out / "candidates.parquet", meta)
        if len(self.labels):
            write_parquet(self.labels, self.out / "labels.parquet", meta)
        if self.verified is not None:
            write_parquet(self.verified, self.out / "verified_labels.parquet", meta)

    # -- the loop -------------------------------------------------------------------------
    def run(self) -> dict:
        t0 = time.perf_counter()
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "calibration.toml").write_text(self.cal.text)
        self._run_wave(self._new(_design_units(self.cal), 0), 0)
        for r in range(1, self.cal.refine.rounds + 1):
            best = self.ranked().head(self.cal.refine.around)
            if not len(best):
                self.say(f"refinement round {r}: no feasible candidate to refine around")
                break
            units = np.array([[p.to_unit(row[p.name]) for p in self.cal.free]
                              for _, row in best.iterrows()])
            self._run_wave(self._new(_refine_units(self.cal, units, r), r), r)
        if self.cal.refine.verify and len(self.ranked()):
            self._verify_best(self.cal.refine.verify)
        return self.finish(time.perf_counter() - t0)

    def finish(self, wall_s: float) -> dict:
        ranked = self.ranked()
        summary = {"candidates": len(self.candidates),
                   "feasible": int(self.candidates["feasible"].sum()),
                   "entries": int(self.target["clear"].sum()), "wall_s": wall_s}
        if len(ranked):
            best = ranked.iloc[0]
            if "matched_robust" in best and pd.notna(best["matched_robust"]):
                summary.update(matched_verified=int(best["matched_verified"]),
                               matched_robust=int(best["matched_robust"]))
            summary.update(best=int(best["candidate"]), matched=int(best["matched"]),
                           agreement=float(best["agreement"]),
                           values={p.name: _plain(best[p.name]) for p in self.cal.parameters})
            summary["identifiability"] = identifiability(self.cal, ranked)
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
        return summary

    # -- the best candidate ---------------------------------------------------------------
    def write_best(self) -> tuple[Path, Path] | None:
        """best_rotor.toml and best_study.toml of the best candidate (None if there is
        none)."""
        ranked = self.ranked()
        if not len(ranked):
            return None
        best = ranked.iloc[0]
        values = {p.name: best[p.name] for p in self.cal.parameters}
        res = resolve(self.cal, self.base, values)
        data = tomllib.loads(with_values(self.base, res.rotor).text)
        header = (f"Rotor calibrated by rotor-ensemble calibrate ({self.cal.name}): candidate "
                  f"{int(best['candidate'])}, {int(best['matched'])} of "
                  f"{int(best['entries'])} clear target entries\n"
                  + "\n".join(f"{p.name} = {_plain(values[p.name])!r}"
                              for p in self.cal.parameters))
        rotor_path = self.out / "best_rotor.toml"
        rotor_path.write_text(dumps(data, header))
        study_path = self.out / "best_study.toml"
        study_path.write_text(_study_text(self.cal, res.columns, rotor_path.name))
        return rotor_path, study_path


def rank(candidates: pd.DataFrame) -> pd.DataFrame:
    """The feasible, scored rows of a candidates table, best first (module docstring): the
    verified by their robust matches, then by matched clear entries, fewer unsettled
    labels, the earlier candidate."""
    c = candidates
    if "matched" not in c:
        return c.iloc[:0]
    c = c[c["feasible"] & c["matched"].notna()]
    robust = (c["matched_robust"].fillna(-1) if "matched_robust" in c
              else pd.Series(-1, index=c.index))
    return (c.assign(_robust=robust)
            .sort_values(["_robust", "matched", "unsettled", "candidate"],
                         ascending=[False, False, True, True])
            .drop(columns="_robust"))


def _plain(v):
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v


def _study_text(cal: Calibration, columns: dict, rotor_file: str) -> str:
    """The study's sweep file on the best rotor: its own text with ``rotor`` pointing at it
    and the candidate's variant-column values in [fixed]."""
    data = tomllib.loads(cal.study.text)
    data["name"] = f"{cal.study.name}_best"
    data["title"] = f"{cal.study.title}, on the rotor calibrated by {cal.name}"
    data["rotor"] = rotor_file
    fixed = dict(data.get("fixed", {}))
    fixed.update({k: _plain(v) for k, v in columns.items()})
    if fixed:
        data["fixed"] = fixed
    header = (f"The study of the calibration {cal.name} on its best rotor "
              f"(written by rotor-ensemble calibrate).")
    return dumps(data, header)


def identifiability(cal: Calibration, ranked: pd.DataFrame) -> dict:
    """Per fitted parameter, the span of its values over the candidates that reach the best
    agreement: their least and largest value, and that span as a share of its range (unit
    coordinates). A share above IDENTIFIABLE_SHARE says the target does not pin the
    parameter down (``identifiable`` false)."""
    top = ranked[ranked["matched"] == ranked["matched"].iloc[0]]
    out = {}
    for p in cal.parameters:
        vals = top[p.name]
        if p.categorical:
            share = (len(pd.unique(vals)) - 1) / (len(p.choices) - 1)
            out[p.name] = {"values": sorted(map(str, pd.unique(vals))), "share": share,
                           "identifiable": share <= IDENTIFIABLE_SHARE}
            continue
        u = np.array([p.to_unit(v) for v in vals])
        share = float(u.max() - u.min()) if len(u) > 1 else 0.0
        out[p.name] = {"low": float(vals.min()), "high": float(vals.max()), "share": share,
                       "candidates": int(len(vals)),
                       "identifiable": share <= IDENTIFIABLE_SHARE}
    return out


def run_calibration(cal: Calibration, out, **kw) -> tuple[Calibrator, dict]:
    """Run ``cal`` into ``out`` (module docstring); the calibrator and its summary."""
    c = Calibrator(cal, out, **kw)
    summary = c.run()
    return c, summary
