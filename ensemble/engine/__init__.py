"""The ensemble engine: variant tables, integration settings and step operators, batches, the
driver of the Taichi kernel and its NumPy step, settling, verification copies, the
full-order reference, results."""
