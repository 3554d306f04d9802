"""rotor-ensemble: ensemble simulation of a rubbing rotor with a loosened pedestal.

SI units throughout the physics; r/min, um and g m appear only at the edges
(rotor files, command line, tables), always named as such.

The public API, importable from here (loaded on first use, so ``import ensemble`` stays
light):

- rotors: :class:`RotorSpec`, :func:`load_rotor` (a TOML file, a built-in rotor's name, or
  None for the default rotor), :func:`with_values` (a rotor with values set by key),
  :class:`RotorModel` (its FE matrices), :class:`Channels` (output names);
- the engine: :class:`Ensemble`, :class:`IntegrationSettings`, :class:`Results`;
- analysis: :func:`analyse` (labels, spectra, tables) -> :class:`Tables`,
  :func:`classify_motion` (one Poincare record);
- studies: :func:`load_sweep`, :class:`Sweep`, :func:`run_sweep` (a crash-safe run folder),
  :func:`load_run`; :class:`Design` (a sampled design) and :func:`sensitivity` (its
  Sobol / Morris / RBD-FAST indices); :func:`load_calibration`, :func:`run_calibration`
  (a rotor fitted to a published regime table);
- export and figures: :func:`write_parquet`, :func:`write_csv`, :func:`read_parquet`,
  :func:`write_report`, :func:`regime_map`, :func:`bifurcation_figure`, :func:`atlas`
  (a run's interactive atlas as a Bokeh layout, for a notebook).
"""

from __future__ import annotations

import importlib
import os

__version__ = "0.1.0"

# The fault modules define Taichi functions, so importing the engine imports Taichi, whose
# import banner would land in the standard output of commands such as ``modal --json``;
# the version in use is in every run's metadata (``taichi_version``) instead.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

_API = {
    "RotorSpec": "model.rotor_file", "load_rotor": "model.rotor_file",
    "with_values": "model.rotor_keys",
    "RotorModel": "model.assembly", "Channels": "model.channels",
    "Ensemble": "engine.driver", "IntegrationSettings": "engine.integration",
    "Results": "engine.results",
    "analyse": "study.tables", "Tables": "study.tables",
    "classify_motion": "analysis.classify",
    "load_sweep": "study.sweep", "Sweep": "study.sweep", "run_sweep": "study.runner",
    "load_run": "study.store", "sensitivity": "study.sensitivity",
    "Design": "analysis.design",
    "load_calibration": "calibration.spec", "run_calibration": "calibration.search",
    "write_parquet": "study.export", "write_csv": "study.export",
    "read_parquet": "study.export",
    "write_report": "report", "regime_map": "figures.regime",
    "bifurcation_figure": "figures.bifurcation", "atlas": "explorer.page",
}
__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'ensemble' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
