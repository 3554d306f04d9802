"""Continuation sweeps: run-up and run-down along one axis, each point starting where the
previous one ended, and the jumps between them.

A sweep with ``continue = "gamma"`` cuts its variants into chains (one per case and value
of every other axis: they run side by side in one ensemble) and walks each chain up the axis
from rest, then back down from the last point's final state (``march``). Every point is a
chunk of the run folder (``ensemble.study.store``) with its final states beside it
(``c<k>-<hash>.state.npz``, written before the chunk's done-marker), and its hash covers the
hash of the point before, so a killed run resumes at the first point it had not finished.

The tables get ``direction`` (``up`` | ``down``), ``step`` (position along the chain) and
``cell`` (the variant id of the grid point, the same in both directions); ``jumps.parquet``
lists the jumps (``find_jumps``), each marked where it bounds a stretch on which run-up and
run-down differ (``hysteresis``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from ..engine.starts import States
from ..model.channels import Channels
from ..model.rotor_file import load_rotor
from .export import write_parquet
from .store import RunDir, RunLock, chunk_hash, load_run
from .summary import summary
from .sweep import Sweep
from .tables import analyse
from .workers import Progress, natural_frequencies

JUMPS_FILE = "jumps.parquet"
JUMP_REL = 0.2  # an amplitude jump: > 20 % of the larger amplitude ...
JUMP_FACTOR = 4.0  # ... and > 4 x the chain's median change between neighbouring points
HYSTERESIS_REL = 0.05  # up and down differ: another label, or amplitudes > 5 % apart


def sweep_order(n_points: int) -> list[tuple[str, int]]:
    """The points of a chain in the order they run: up 0 ... n-1, then down n-1 ... 0."""
    return [("up", k) for k in range(n_points)] + [("down", k)
                                                   for k in range(n_points - 1, -1, -1)]


def march(n_points: int, integrate: Callable, start=None) -> None:
    """Walk a chain up and down: ``integrate(direction, k, state)`` runs point k from
    ``state`` (None: at rest) and returns its final state; the down pass starts from the
    final state of the top point of the up pass."""
    state = start
    for direction, k in sweep_order(n_points):
        state = integrate(direction, k, state)


def find_jumps(table: pd.DataFrame, axis: str, keys: list[str], amplitude: str,
               label: str = "motion") -> pd.DataFrame:
    """Abrupt changes between neighbouring points of each chain and direction, in the order
    of travel: the label changes (``kind`` 'label'), or the amplitude changes by more than
    JUMP_REL of the larger one and JUMP_FACTOR x the chain's median change ('amplitude'),
    or both ('label+amplitude'); ``hysteresis``: the jump starts or ends at a point where
    run-up and run-down differ (``hysteresis``)."""
    rows = []
    for key, g in table.groupby([*keys, "direction"], sort=True):
        key = key if isinstance(key, tuple) else (key,)
        up = key[-1] == "up"
        g = g.sort_values(axis, ascending=up)
        a = g[amplitude].to_numpy(float)
        lab = g[label].astype(str).to_numpy()
        d = np.abs(np.diff(a))
        rel = d / np.maximum(np.maximum(a[1:], a[:-1]), 1e-300)
        typical = np.median(d) if len(d) else 0.0
        for i in range(len(d)):
            amp = rel[i] > JUMP_REL and d[i] > JUMP_FACTOR * typical
            lbl = lab[i] != lab[i + 1]
            if not (amp or lbl):
                continue
            rows.append({**dict(zip([*keys, "direction"], key, strict=True)),
                         f"from_{axis}": g[axis].iloc[i], f"to_{axis}": g[axis].iloc[i + 1],
                         "from_motion": lab[i], "to_motion": lab[i + 1],
                         f"from_{amplitude}": a[i], f"to_{amplitude}": a[i + 1],
                         "kind": "+".join(k for k, on in (("label", lbl), ("amplitude", amp))
                                          if on)})
    cols = [*keys, "direction", f"from_{axis}", f"to_{axis}", "from_motion", "to_motion",
            f"from_{amplitude}", f"to_{amplitude}", "kind"]
    jumps = pd.DataFrame(rows, columns=cols)
    band = hysteresis(table, axis, keys, amplitude, label)
    inside = {(*(r[k] for k in keys), round(float(r[axis]), 12))
              for _, r in band[band.differs].iterrows()}
    jumps["hysteresis"] = np.array(
        [any((*(r[k] for k in keys), round(float(r[f"{end}_{axis}"]), 12)) in inside
             for end in ("from", "to")) for _, r in jumps.iterrows()], dtype=bool)
    return jumps


def hysteresis(table: pd.DataFrame, axis: str, keys: list[str], amplitude: str,
               label: str = "motion") -> pd.DataFrame:
    """Run-up against run-down at every point of every chain: ``differs`` where the two
    directions ended on different motions (another label, or amplitudes more than
    HYSTERESIS_REL apart: ``amplitude_differs``): the points where two attractors
    coexist."""
    idx = [*keys, axis]
    up = table[table.direction == "up"].set_index(idx)
    down = table[table.direction == "down"].set_index(idx)
    both = up[[label, amplitude]].add_suffix("_up").join(
        down[[label, amplitude]].add_suffix("_down"), how="inner")
    a, b = both[f"{amplitude}_up"], both[f"{amplitude}_down"]
    rel = (a - b).abs() / np.maximum(np.maximum(a, b), 1e-300)
    both["amplitude_differs"] = rel > HYSTERESIS_REL
    both["differs"] = (both[f"{label}_up"] != both[f"{label}_down"]) | both.amplitude_differs
    return both.reset_index()


PARAMETERS = ("gap", "mu", "eps_N", "kappa", "k_b1", "c_b1", "delta_1", "unbalance_scale",
              "c_rub", "eps_T", "pedestal_law", "slip")


def chain_keys(table: pd.DataFrame, axis: str, axes: list[str]) -> list[str]:
    """What tells the chains apart: the case, the other axes, and any parameter that the
    [[cases]] set differently (two coupled cases at two kappa values are two chains)."""
    keys = ["case", *[a for a in axes if a != axis]]
    first = table[np.isclose(table[axis], table[axis].min())]
    extra = [c for c in PARAMETERS if c in table and c not in keys and c != axis
             and first[c].nunique() > 1]
    if "kappa" in extra:  # k_b1 and c_b1 follow from it
        extra = [c for c in extra if c not in ("k_b1", "c_b1", "k_b2")]
    return keys + extra


def chains(table: pd.DataFrame, axis: str, axes: list[str]) -> tuple[list[str], list]:
    """The chain keys (``chain_keys``) and, per point of the axis, the rows of every chain
    at it (one row per chain, in chain order)."""
    keys = chain_keys(table, axis, axes)
    values = np.sort(table[axis].unique())
    points = []
    for v in values:
        rows = table[np.isclose(table[axis], v)].sort_values(keys, kind="stable")
        if rows.duplicated(keys).any():
            raise ValueError(f"continue = {axis!r}: two variants share a chain at "
                             f"{axis} = {v:g} ({', '.join(keys)} equal)")
        points.append(rows)
    n = {len(p) for p in points}
    if len(n) != 1:
        raise ValueError(f"continue = {axis!r}: every chain needs every {axis} value "
                         f"(a full grid)")
    return keys, points


def run_continuation(sweep: Sweep, out, progress: bool = True, threads: int | None = None):
    """Run a continuation sweep into ``out``: the tables (as ``run_sweep``), the jumps and a
    summary."""
    t0 = time.perf_counter()
    ens = Ensemble(load_rotor(sweep.rotor), sweep.settings, threads=threads)
    table = ens.prepare(sweep.variants)
    axis = sweep.continue_axis
    keys, points = chains(table, axis, list(sweep.axes))
    run = RunDir(out)
    lock = RunLock(out)  # one run per folder, as run_sweep
    lock.acquire()
    try:
        return _continue(sweep, out, ens, table, keys, points, run, progress, t0)
    finally:
        lock.release()


def _continue(sweep, out, ens, table, keys, points, run, progress, t0):  # noqa: PLR0913
    """``run_continuation``'s work, in the folder it holds. (Many arguments on purpose:
    what the caller has prepared.)"""
    axis = sweep.continue_axis
    settings = dataclasses.asdict(sweep.settings)
    rotor_text = ens.model.spec.text
    run.prepare(sweep.text)
    order = sweep_order(len(points))
    n_runs = len(order) * len(points[0])
    bar = Progress(n_runs, 0, n_runs, 0, progress, sweep.name)  # points weigh alike
    done_keys, ran = [], []  # (index, hash) of every point; the variant ids run now
    natural = natural_frequencies(ens)

    def integrate(direction: str, k: int, state):
        index = len(done_keys)
        rows = points[k].assign(cell=points[k].variant_id, direction=direction, step=index,
                                variant_id=points[k].variant_id + (0 if direction == "up"
                                                                   else len(table)))
        before = done_keys[-1][1] if done_keys else ""  # a point depends on the one before
        h = chunk_hash(rows.assign(after=before), settings, rotor_text)
        done_keys.append((index, h))
        state_path = run.chunks / f"c{index:05d}-{h}.state.npz"
        if run.done(index, h) and state_path.exists():
            bar.advance(len(rows), len(rows))
            return States.load(state_path)
        res = ens.run(rows, starts=state)
        tab = analyse(res, natural_hz=natural)
        tab.meta.update(sweep.meta())
        for old in run.chunks.glob(f"c{index:05d}-*.state.npz"):
            old.unlink()
        res.final.save(state_path)
        run.write_chunk(index, h, tab, extra=(state_path,))  # its manifest holds the state
        ran.extend(rows.variant_id)
        bar.advance(len(rows), len(rows))
        return res.final

    march(len(points), integrate)
    bar.close()
    run.assemble(done_keys, meta={**sweep.meta(), "chain_keys": keys})
    tables = load_run(out)
    pp = f"pp_{Channels.of_table(tables.variants).rub_y}_m"
    jumps = find_jumps(tables.variants, axis, keys, pp)
    write_parquet(jumps, Path(out) / JUMPS_FILE, {**tables.meta, "table": "jumps"})
    ids = np.asarray(ran, dtype=np.int64)
    s = summary([tables.variants], tables.meta, time.perf_counter() - t0,
                len(ran) // len(points[0]), len(done_keys),
                lambda v: np.isin(v.variant_id.to_numpy(), ids))
    s["jumps"] = jumps
    return tables, s


def print_jumps(jumps: pd.DataFrame, path) -> None:
    """The jumps by kind, and those of the amplitude that bound a hysteresis stretch."""
    kinds = ", ".join(f"{n} {k}" for k, n in jumps.kind.value_counts().items())
    print(f"  jumps: {len(jumps)} ({kinds or 'none'}): {path}")
    hyst = jumps[jumps.hysteresis.astype(bool) & jumps.kind.str.contains("amplitude")]
    print(f"  amplitude jumps where run-up and run-down differ: {len(hyst)}")
    if len(hyst):
        print("    " + hyst.drop(columns="hysteresis").to_string(index=False)
              .replace("\n", "\n    "))
