"""How long a sweep will take on this host: the pace of the last run here, kept per host.

A run of tasks on worker processes ends by recording its pace (:func:`record_pace`):

- ``rate``: the variant-steps its tasks integrated per second of a worker's busy time
  (integration, labelling, packing the tables: all a task does), for the threads each
  worker had;
- ``overhead_s``: the seconds of the run beside the busiest worker's busy time (starting
  the worker processes and their engines, the plan, assembling and writing the tables),
  kept apart for a run that started its worker processes (``cold``) and one that found
  them running (``warm``: the second sweep of a command).

The next run on this host (the same machine name, processor and core count) plans with
them (those of the last run of the same sweep, where there is one, else of the last run
of any), the rate scaled by the host's DGEMM rate on one core now against then (a host's
speed drifts; :func:`dgemm_gflops`, a tenth of a second; :func:`estimate_wall`): its
tasks' costs, scheduled longest first on its workers as they will run
(:func:`makespan`), over the rate, plus the overhead. A task's cost is the variant-steps
its rows needed the last time they ran here (:class:`WorkMemo`, by chunk: the same rows,
rotor and settings), else their planned variant-steps, which count the planned transient
in full (an upper bound where a transient ends early, ``ensemble.engine.settle``: the
estimate is then a range, its short end as if every transient that can end early did at
its first probe). A host with no run yet plans with ``REFERENCE_RATE`` scaled the same
way against the host that rate was measured on, and says so.

A run on a Dask cluster keeps its pace and plans the same way, keyed by the cluster (its
workers' hosts and threads, :func:`cluster_id`) instead of this host, and scaled by the
workers' own DGEMM rates on one core (measured on each worker at the start of the run); a
cluster with no run yet plans with this host's pace scaled by its workers' DGEMM rate
against this host's (:func:`load_cluster_pace`). The workers' rates also weigh its slots:
a task goes to the slot that ends it first (:func:`makespan` with ``speeds``).

The file is ``$ROTOR_ENSEMBLE_CACHE`` or ``$XDG_CACHE_HOME/rotor-ensemble`` (default
``~/.cache/rotor-ensemble``), ``pace.json`` and ``work.json``; a file that cannot be read
or written is left alone (the plan falls back, the run goes on).
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Variant-steps per second of one worker process with one Taichi thread, end to end, on
# the host where it was measured (the main job's studies, default settings), and that
# host's DGEMM rate on one core (GFLOP/s): what a host with no run yet is scaled from.
REFERENCE_RATE = 3.5e6
REFERENCE_DGEMM_GFLOPS = 50.0
REFERENCE_OVERHEAD_S = {"cold": 4.0, "warm": 1.5}
MEMO_ROWS = 200_000  # rows whose work WorkMemo keeps (the oldest chunks go first)
ESTIMATE_SPREAD = 1.3  # an estimate whose ends differ by less is said as one figure


def cache_dir() -> Path:
    env = os.environ.get("ROTOR_ENSEMBLE_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rotor-ensemble"


def host_id() -> str:
    """This machine's name, processor and core count."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    return f"{platform.node()} | {cpu} | {os.cpu_count()} cores"


def dgemm_gflops(n: int = 768, repeats: int = 5, threads: int = 1) -> float:
    """This host's rate of a float64 matrix product of order n on ``threads`` BLAS
    threads (GFLOP/s, the best of ``repeats``); on one, what one worker's thread has."""
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    a, b = rng.random((n, n)), rng.random((n, n))
    best = np.inf
    with threadpool_limits(limits=threads):
        a @ b
        for _ in range(repeats):
            t = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - t)
    return 2 * n ** 3 / best / 1e9


@dataclass
class Pace:
    """Variant-steps per second of one worker (``rate``), the run's overhead (s) with cold
    and warm workers, where they come from (``source``, for the plan line), and this host's
    DGEMM rate on one core when they were read (GFLOP/s); on a Dask cluster the mean of its
    workers', and ``speeds``: each slot's rate over ``rate`` (None: all alike)."""

    rate: float
    overhead_s: dict
    source: str
    dgemm: float
    speeds: tuple | None = None


def _read(name: str) -> dict:
    try:
        return json.loads((cache_dir() / name).read_text())
    except (OSError, ValueError):
        return {}


def _write(name: str, data: dict) -> None:
    path = cache_dir() / name
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)
    except OSError:
        pass


def _key(threads: int, sweep: str | None = None, where: str | None = None) -> str:
    key = f"{where or host_id()} | {threads} threads a worker"
    return key if sweep is None else f"{key} | {sweep}"


def cluster_id(hosts: dict, threads: dict) -> str:
    """A Dask cluster by its workers: each one's host (``host_id`` as the worker gives it)
    and its threads, by worker address in ``hosts`` and ``threads``, sorted."""
    return "dask: " + "; ".join(sorted(f"{hosts[a]} x {threads.get(a, 1)}" for a in hosts))


def _kept_pace(kept: dict, g: float, where: str, rate_of: str, speeds=None) -> Pace:
    """A kept pace (``record_pace``'s entry) scaled by the DGEMM rate ``g`` now (GFLOP/s on
    one core) against then; ``where`` and ``rate_of`` name the host or cluster for the
    plan line."""
    then = float(kept.get("dgemm_gflops") or g)
    over = {**REFERENCE_OVERHEAD_S, **kept.get("overhead_s", {})}
    return Pace(float(kept["rate"]) * g / then, over,
                f"the pace of the last run on {where} ({kept.get('sweep', '?')}, "
                f"{kept.get('when', '?')}) scaled by {rate_of} on one core, "
                f"{g:.0f} GFLOP/s now against {then:.0f} then", g, speeds)


def load_pace(threads: int, sweep: str | None = None) -> Pace:
    """The pace of the last run of ``sweep`` on this host with ``threads`` Taichi threads a
    worker (its tasks' sizes and transients are the run's), else of the last run of any
    sweep, scaled by its DGEMM rate now against then (a host's speed drifts); with none,
    the reference scaled the same way."""
    data = _read("pace.json")
    kept = data.get(_key(threads, sweep)) or data.get(_key(threads))
    g = dgemm_gflops()
    if kept:
        return _kept_pace(kept, g, "this host", "its DGEMM rate")
    rate = REFERENCE_RATE * threads * g / REFERENCE_DGEMM_GFLOPS
    return Pace(rate, dict(REFERENCE_OVERHEAD_S),
                f"no run on this host yet: the reference pace scaled by its DGEMM rate on one "
                f"core, {g:.0f} GFLOP/s against {REFERENCE_DGEMM_GFLOPS:.0f}", g)


def load_cluster_pace(cluster: str, worker_dgemm: dict, slots: dict, threads: int | None,
                      sweep: str | None = None) -> Pace:
    """The pace of the last run of ``sweep`` (else of any) on the Dask cluster ``cluster``
    (:func:`cluster_id`), scaled by its workers' DGEMM rates on one core now
    (``worker_dgemm``, by worker address) against then; with none, this host's pace
    (:func:`load_pace`) scaled by the workers' rate against this host's. ``slots``: each
    worker's threads (its task slots), which get its rate (``Pace.speeds``)."""
    g = float(np.mean(list(worker_dgemm.values())))
    speeds = tuple(worker_dgemm[a] / g for a in sorted(worker_dgemm)
                   for _ in range(max(1, int(slots.get(a, 1)))))
    n = len(worker_dgemm)
    data = _read("pace.json")
    t = threads or 1
    kept = data.get(_key(t, sweep, cluster)) or data.get(_key(t, where=cluster))
    if kept:
        return _kept_pace(kept, g, "this Dask cluster", f"its {n} workers' DGEMM rate", speeds)
    here = load_pace(t, sweep)
    return Pace(here.rate * g / here.dgemm, here.overhead_s,
                f"no run on this Dask cluster yet: this host's pace ({here.source}) scaled "
                f"by the {n} workers' DGEMM rate on one core, {g:.0f} GFLOP/s against "
                f"{here.dgemm:.0f} here", g, speeds)


# Many arguments on purpose: what the run measured, and of what.
def record_pace(threads: int, work: float, busy_s: float, overhead_s: float,  # noqa: PLR0913
                warm: bool, sweep: str, dgemm: float | None = None,
                cluster: str | None = None) -> None:
    """Keep this run's pace for the next run on this host (module doc), with the host's
    DGEMM rate on one core over the run (``dgemm``: at its start; the mean with one
    measured now). ``cluster`` (:func:`cluster_id`): a run on that Dask cluster, kept
    under it with ``dgemm`` its workers' mean rate at the start."""
    if not (work > 0 and busy_s > 0):
        return
    data = _read("pace.json")
    # (a cluster's workers were measured at the start; this host's rate is not theirs)
    gflops = (dgemm if cluster is not None and dgemm is not None else
              dgemm_gflops() if dgemm is None else 0.5 * (dgemm + dgemm_gflops()))
    for key in (_key(threads, where=cluster), _key(threads, sweep, cluster)):
        over = dict(data.get(key, {}).get("overhead_s", {}))
        over["warm" if warm else "cold"] = max(0.0, float(overhead_s))
        data[key] = {"rate": work / busy_s, "overhead_s": over, "sweep": sweep,
                     "when": time.strftime("%Y-%m-%d %H:%M"),
                     "dgemm_gflops": gflops}
    _write("pace.json", data)


def makespan(costs, workers: int, speeds=None) -> float:
    """When the last of the tasks ends, taken longest first by ``workers`` workers that each
    take the next task as they finish (the schedule of ``ensemble.study.workers``), in the
    costs' units. ``speeds``: each worker's rate relative to 1 (then one worker a speed);
    a task goes to the worker that would end it first."""
    speeds = (1.0,) * max(1, workers) if speeds is None else speeds
    ends = [0.0] * len(speeds)
    for c in sorted((float(c) for c in costs), reverse=True):
        i = min(range(len(ends)), key=lambda k: ends[k] + c / speeds[k])
        ends[i] += c / speeds[i]
    return max(ends, default=0.0)


def estimate_wall(costs, workers: int, pace: Pace, warm: bool) -> float:
    """Seconds a run of tasks of these costs (variant-steps) takes (module doc)."""
    return (makespan(costs, workers, pace.speeds) / pace.rate
            + pace.overhead_s["warm" if warm else "cold"])


def describe_estimate(low: float, high: float) -> str:
    """'about 12 s', or 'between 40 s and 3 min' where a run's transients may end early
    (a range wider than ESTIMATE_SPREAD)."""
    from .plan import duration

    if high <= ESTIMATE_SPREAD * low:
        return f"about {duration(high)}"
    return (f"between {duration(low)} and {duration(high)} (the short end if every "
            f"transient that can end early does at its first probe)")


class WorkMemo:
    """The variant-steps each row of a chunk needed when it last ran on this host, by chunk
    hash (the hash covers the rows, the rotor and the settings) and run (``None``: all of
    a variant's runs together; else ``ensemble.engine.verify.RUNS``)."""

    def __init__(self):
        self.data = _read("work.json")
        self.changed = False

    def cost(self, key: str, rows: slice, run: str | None) -> float | None:
        """The recorded work of rows ``rows`` of chunk ``key`` in run ``run``, or None."""
        kept = self.data.get(key, {}).get(str(run))
        if kept is None:
            return None
        part = kept[rows]
        return float(sum(part)) if len(part) and None not in part else None

    # Many arguments on purpose: where the rows sit, and what they needed.
    def keep(self, key: str, n: int, rows: slice, run: str | None,  # noqa: PLR0913
             work) -> None:
        entry = self.data.pop(key, {})  # (re-inserted: the newest last)
        kept = entry.get(str(run)) or [None] * n
        kept[rows] = [float(w) for w in work]
        entry[str(run)] = kept
        self.data[key] = entry
        self.changed = True

    def save(self) -> None:
        if not self.changed:
            return
        total = sum(len(v) for e in self.data.values() for v in e.values())
        while total > MEMO_ROWS and len(self.data) > 1:
            oldest = next(iter(self.data))
            total -= sum(len(v) for v in self.data.pop(oldest).values())
        _write("work.json", self.data)
