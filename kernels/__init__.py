"""Taichi kernels for the ensemble engine (flat arrays in, flat arrays out)."""
