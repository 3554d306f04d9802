"""The target of a calibration: published motion types, and how well a run reproduces them.

A target table is a CSV file (lines starting with ``#`` are comments) with the columns

    case, <swept column>, channel, motion[, clear]

- ``case``: rub, looseness, coupled or healthy, as in the study;
- the swept column (``gamma`` for a speed study, ``kappa`` for a bolt study, ...): the value
  of the study's axis the entry is read at;
- ``channel``: where the source reads the motion, by role (never a node number):
  ``rub node`` (y at the rub node), ``pedestal bearing`` (y at the node whose bearing sits
  on the loosened pedestal) or ``state`` (the whole state, ``motion``);
- ``motion``: P1 ... P<n>, quasi-periodic, chaotic, or ``no-contact`` (the rotor never
  touches the stop; only for cases with a rub);
- ``clear``: false where the source contradicts itself; such entries are reported, never
  scored (default true).

A run's label for an entry is the motion at its channel, or ``no-contact`` for a case with
a rub whose rotor never touched the stop (the source codes those entries so), or
``diverged``. Agreement is the share of the clear entries whose label equals the target;
of a verified run, ``robust`` says whether the point's label stays at half the step and
from a nudged start (``label_robust``), and a robust match is one that does.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from ..engine.variants import CASES
from ..model.channels import Channels

CHANNELS = ("rub node", "pedestal bearing", "state")
NO_CONTACT = "no-contact"
MOTIONS = re.compile(r"^(P[1-9]\d*|quasi-periodic|chaotic|no-contact)$")


class TargetError(ValueError):
    """A target table that cannot be scored; the message names the row and the column."""


def read_target(path, swept: str) -> pd.DataFrame:
    """The target table at ``path`` with the swept column ``swept``, checked."""
    try:
        t = pd.read_csv(path, comment="#", skipinitialspace=True)
    except (OSError, pd.errors.ParserError) as exc:
        raise TargetError(f"{path}: not a readable CSV table: {exc}") from None
    need = ["case", swept, "channel", "motion"]
    missing = [c for c in need if c not in t]
    if missing:
        raise TargetError(f"{path}: column {missing[0]!r} missing; a target table has "
                          f"{', '.join(need)} and optionally clear")
    if "clear" not in t:
        t["clear"] = True
    t = t[need + ["clear"]].copy()
    for i, r in t.iterrows():
        where = f"{path}, row {i + 1}"
        if r["case"] not in CASES:
            raise TargetError(f"{where}, case: {r['case']!r}; allowed {', '.join(CASES)}")
        if r["channel"] not in CHANNELS:
            raise TargetError(f"{where}, channel: {r['channel']!r}; allowed "
                              f"{', '.join(CHANNELS)}")
        if not isinstance(r["motion"], str) or not MOTIONS.match(r["motion"]):
            raise TargetError(f"{where}, motion: {r['motion']!r}; allowed P1, P2, ..., "
                              f"quasi-periodic, chaotic, no-contact")
        if r["motion"] == NO_CONTACT and not CASES[r["case"]][0]:
            raise TargetError(f"{where}: 'no-contact' for case {r['case']!r}, which has no rub")
    t[swept] = pd.to_numeric(t[swept], errors="coerce")
    if t[swept].isna().any():
        raise TargetError(f"{path}, column {swept!r}: every entry needs a number")
    clear = t["clear"].map(lambda x: str(x).strip().lower())
    if not clear.isin(["true", "false"]).all():
        raise TargetError(f"{path}, column 'clear': true or false")
    t["clear"] = clear == "true"
    if t.duplicated(["case", swept, "channel"]).any():
        r = int(np.flatnonzero(t.duplicated(["case", swept, "channel"]))[0])
        raise TargetError(f"{path}, row {r + 1}: a second entry for the same case, value and "
                          f"channel")
    return t.reset_index(drop=True)


def channel_column(channel: str, ch: Channels) -> str:
    """The variants-table column of a target channel for a rotor's channel names."""
    return {"rub node": f"motion_{ch.rub_y}", "pedestal bearing": f"motion_{ch.bearing_y}",
            "state": "motion"}[channel]


def run_labels(variants: pd.DataFrame, target: pd.DataFrame, swept: str,
               by: list[str] | None = None) -> pd.DataFrame:
    """The target entries with the run's label beside each (``label``, ``match``), for every
    group of ``by`` columns (a calibration's candidates); an entry the run lacks gets no
    label (NaN) and does not match."""
    by = list(by or [])
    ch = Channels.of_table(variants)
    v = variants.copy()
    v["_key"] = np.round(v[swept].astype(float), 9)
    t = target.rename(columns={"motion": "target"}).assign(
        _key=np.round(target[swept].astype(float), 9))
    cols = ["case", "_key", "rub", "rub_contact", "diverged", "motion", "label_robust",
            f"motion_{ch.rub_y}", f"motion_{ch.bearing_y}", *by]
    if by:  # every entry for every group, whether its run has the entry or not
        t = t.merge(v[by].drop_duplicates(), how="cross")
    m = t.merge(v[[c for c in dict.fromkeys(cols) if c in v]], on=[*by, "case", "_key"],
                how="left")
    label = pd.Series(np.nan, index=m.index, dtype=object)
    for channel in CHANNELS:
        rows = m["channel"] == channel
        label[rows] = m.loc[rows, channel_column(channel, ch)]
    touched = m["rub_contact"].astype("boolean").fillna(False).astype(bool)
    label[m["rub"].astype("boolean").fillna(False).astype(bool) & ~touched
          & m["motion"].notna()] = NO_CONTACT
    label[m["diverged"].astype("boolean").fillna(False).astype(bool)] = "diverged"
    m["label"] = label
    m["match"] = m["label"] == m["target"]
    keep = [*by, "case", swept, "channel", "target", "clear", "label", "match"]
    if "label_robust" in m:  # verified runs: whether the label survives (ensemble.engine.verify)
        m["robust"] = m["label_robust"].astype("boolean")
        keep.append("robust")
    return m[keep].rename(columns={"target": "motion"}).reset_index(drop=True)


def agreement(labels: pd.DataFrame, by: list[str] | None = None) -> pd.DataFrame:
    """Matched clear entries, clear entries and their share, in all and per case, for each
    group of ``by`` (one row without)."""
    by = list(by or [])
    c = labels[labels["clear"]]
    key = by if by else (lambda _: 0)
    out = c.groupby(key)["match"].agg(matched="sum", entries="size")
    if "robust" in c:
        robust = c["match"] & c["robust"].fillna(False).astype(bool)
        out["matched_robust"] = robust.groupby([c[b] for b in by] if by
                                               else np.zeros(len(c), dtype=int)).sum()
    for case in pd.unique(c["case"]):
        part = c[c["case"] == case].groupby(key)["match"].agg(["sum", "size"])
        out[f"matched_{case}"] = part["sum"]
        out[f"entries_{case}"] = part["size"]
    out["agreement"] = out["matched"] / out["entries"]
    return out.reset_index(drop=not by)


def entry_name(case: str, swept: str, value: float) -> str:
    """A column name for one entry: ``label_rub_gamma_2.5``."""
    return f"label_{case}_{swept}_{value:g}"
