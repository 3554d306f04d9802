"""Shared test set-up.

BLAS on one thread (the machine has 2 cores, and Taichi's threads need them); one Taichi
runtime for the whole session, initialised by the first test that asks for it.
"""

import os
import tempfile

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
# Runs keep their pace per host (ensemble.study.pace): the tests' in a folder of their own.
os.environ.setdefault("ROTOR_ENSEMBLE_CACHE", tempfile.mkdtemp(prefix="rotor-ensemble-"))

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def taichi_cpu():
    from ensemble.kernels.runtime import ensure_init

    return ensure_init("cpu")


@pytest.fixture(scope="session")
def engine(taichi_cpu):
    """The default rotor's engine with default settings (shared: its set-up costs ~1 s)."""
    from ensemble.engine.driver import Ensemble

    return Ensemble()
