"""Sweep files shipped with rotor-ensemble (TOML; see ensemble.study.sweep)."""
