"""Calibration of a rotor to a published regime table: ``rotor-ensemble calibrate``.

A model-updating loop in the engine's own terms. A calibration file
(:mod:`ensemble.calibration.spec`) names the rotor-file values left open (parameters, each
with a range and a scale), the constraints every candidate must meet first (critical speeds
from the modal model, :mod:`ensemble.calibration.constraints`), the published motion types
to reproduce (:mod:`ensemble.calibration.target`) and the study that produces them (a sweep
file). :mod:`ensemble.calibration.search` samples candidates space-filling, then refines
around the best, and runs every wave of candidates as one ensemble (each candidate a rotor
of its own in the same batches, ``ensemble.engine.rotors``), chunked and resumable like any
sweep. The results are the candidates table, the best candidate as a rotor file, its study
rerun with verification, and the figures (:mod:`ensemble.figures.calibration`).
"""
