"""The one Taichi runtime of a process: initialised on first use, never at import."""

from __future__ import annotations

import os

import taichi as ti

_STATE: dict = {}


def ensure_init(arch: str = "cpu", threads: int | None = None) -> str:
    """Initialise Taichi once (f64, no fast math); later calls must ask for the same arch.

    ``arch``: 'cpu', 'cuda' or 'auto' (CUDA where present, else CPU). ``threads``: CPU
    threads (default: all cores). Returns the arch in use.
    """
    if _STATE:
        clash_arch = arch not in ("auto", _STATE["arch"])
        clash_threads = threads is not None and threads != _STATE["threads"]
        if clash_arch or clash_threads:
            raise RuntimeError(
                f"Taichi is already initialised in this process with arch={_STATE['arch']!r},"
                f" threads={_STATE['threads']}; one runtime per process")
        return _STATE["arch"]
    archs = {"cpu": ti.cpu, "cuda": ti.cuda, "auto": None}
    if arch not in archs:
        raise ValueError(f"arch {arch!r}; allowed cpu, cuda, auto")
    # make_cpu_multithreading_loop=False: Taichi 1.7 otherwise cuts a CPU range-for into
    # one static block per thread of at least 512 iterations, so a batch of fewer than 513
    # variants ran on one core, and a larger one waited for its costliest block. Without
    # that pass the loop hands out default_cpu_block_dim = 1 variant at a time to whichever
    # thread is free. (The pass's switch is not part of Taichi's offline-cache key; the
    # block size is, so kernels cached under Taichi's defaults are not picked up.)
    # cfg_optimization=False: Taichi's own control-flow-graph passes (store forwarding,
    # dead-store elimination) take most of the time of compiling ``ensemble.kernels.
    # newmark.revolution`` (ControlFlowGraph::reaching_definition_analysis), and LLVM's
    # passes, which run after them, do the same work on this kernel: without them it
    # compiles several times faster, to nearly the same LLVM IR and the same bits. The
    # switch is part of Taichi's offline-cache key.
    kw = dict(default_fp=ti.f64, default_ip=ti.i32, fast_math=False,
              log_level=ti.WARN, offline_cache=True, make_cpu_multithreading_loop=False,
              default_cpu_block_dim=1, cfg_optimization=False)
    if threads is not None:
        kw["cpu_max_num_threads"] = int(threads)
    if arch == "auto":
        try:
            ti.init(arch=ti.cuda, **kw)
            used = "cuda"
        except Exception:  # no CUDA device: fall back to the CPU
            ti.init(arch=ti.cpu, **kw)
            used = "cpu"
    else:
        ti.init(arch=archs[arch], **kw)
        used = arch
    actual = ti.lang.impl.current_cfg().arch
    if used == "cuda" and actual != ti.cuda:
        used = "cpu"  # Taichi fell back by itself
    _STATE.update(arch=used, threads=threads, pid=os.getpid())
    return used


def current_arch() -> str | None:
    return _STATE.get("arch")


def device_array(a, vector: bool = False):
    """A Taichi ndarray (in the device's memory on CUDA) holding a copy of the NumPy array a
    (float64 or int32); with ``vector``, an ndarray of vectors of a.shape[-1] over
    a.shape[:-1] (float64), as the kernels' vector arguments take."""
    import numpy as np

    a = np.ascontiguousarray(a)
    if vector:
        out = ti.Vector.ndarray(a.shape[-1], ti.f64, a.shape[:-1])
    else:
        dtype = {np.dtype(np.float64): ti.f64, np.dtype(np.int32): ti.i32}[a.dtype]
        out = ti.ndarray(dtype, a.shape)
    out.from_numpy(a)
    return out
