"""Which variants share a thread of the kernel: its groups of lanes.

``ensemble.kernels.newmark.revolution`` steps the variants of a group side by side, one a
lane, in one thread (``advance``): their Newton solves interleave, and where the group
shares its operators (``shared``) each operator column is loaded once for all its lanes.
The groups are the rows of an int32 array (G, lanes), each entry a row of the batch's
arrays or -1 for a lane left empty. Only active rows are grouped; a group's work is its
longest lane's, so rows of like work (revolutions x steps) share a group, and groups go
to the threads longest first: the kernel's threads take the groups in order, one at a
time, and a long variant taken last would run alone while the other threads wait (a
study's speeds differ severalfold in their steps per revolution).

- One lane: every active variant a group (with twins its twin follows it in the thread);
- with twins (``b.twins`` > 0) and two lanes, a group is a variant and its twin (they
  share their operators and run in step);
- ``shared``: the rows of one operator group (``IPAR.op``: speed and step) in groups of
  ``lanes``;
- else any rows, in groups of ``lanes`` by their work.
"""

from __future__ import annotations

import numpy as np

from ensemble.kernels import layout as L

IP = L.IPAR


def work(ipar: np.ndarray) -> np.ndarray:
    """Steps each row will take in the next launch: IPAR.revs x IPAR.steps."""
    return ipar[:, IP.revs].astype(np.int64) * ipar[:, IP.steps]


def groups(ipar: np.ndarray, twins: int, lanes: int, shared: bool) -> np.ndarray:
    """The groups of the next launch (module doc) for a batch with these ipar rows and
    ``twins`` twin rows."""
    main = ipar.shape[0] - twins
    if twins and lanes > 2:
        raise ValueError(f"lanes={lanes} with twins: a group is a variant and its twin "
                         f"(lanes must be 1 or 2)")
    rows = np.flatnonzero(ipar[:main, IP.active] == 1)
    w = work(ipar)[rows]
    if lanes == 1 or twins:  # a variant a group (its twin follows it, or is its lane 1)
        rows = rows[np.argsort(-w, kind="stable")]
        return (rows[:, None] if lanes == 1 else
                np.stack([rows, rows + twins], axis=1)).astype(np.int32)
    key = ipar[rows, IP.op] if shared else np.zeros(len(rows), dtype=np.int64)
    order = np.lexsort((-w, key))
    rows, key, w = rows[order], key[order], w[order]
    # each key's rows, longest first, in groups of lanes (the last one padded with -1)
    start = np.r_[0, np.flatnonzero(np.diff(key)) + 1] if len(rows) else np.zeros(0, int)
    size = np.diff(np.r_[start, len(rows)])
    run = np.repeat(np.arange(len(start)), size)
    pos = np.arange(len(rows)) - start[run]
    first = np.r_[0, np.cumsum(-(-size // lanes))[:-1]]
    gid = first[run] + pos // lanes
    out = np.full((int(-(-size // lanes).sum()), lanes), -1, dtype=np.int32)
    out[gid, pos % lanes] = rows
    lead = np.zeros(len(out), dtype=np.int64)
    lead[gid[pos % lanes == 0]] = w[pos % lanes == 0]
    return out[np.argsort(-lead, kind="stable")]


def sharing(ipar: np.ndarray, twins: int, lanes: int) -> bool:
    """Whether the next launch groups its rows by operator group: where that fills at
    least three quarters of the lanes (an atlas's variants at one speed), else the lanes
    take any rows (every variant its own operators)."""
    main = ipar.shape[0] - twins
    rows = np.flatnonzero(ipar[:main, IP.active] == 1)
    if twins or lanes == 1 or not len(rows):
        return True
    _, count = np.unique(ipar[rows, IP.op], return_counts=True)
    return len(rows) >= 0.75 * lanes * (-(-count // lanes)).sum()
