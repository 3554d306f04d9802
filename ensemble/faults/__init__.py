"""The faults, one module each, and their registry ``FAULTS``.

A fault module holds everything of one fault: its physics (docstring), its NumPy laws and
their Taichi versions, and what the engine needs to carry it:

- names of its columns: ``PAR`` (float parameters), ``IPAR`` (integer switches), ``HIST``
  (state carried from step to step), ``STATS`` (counts over the recorded window), ``EXTRA``
  (its values at the end of a step, with ``EXTRA_START``), ``RECORD`` (extras kept in the
  time histories, with their channel names), ``TWIN_SCALED`` (history values pulled back
  with a Lyapunov twin's separation); ``ensemble.kernels.layout`` numbers them;
- ``pack(table, ctx, par, ipar, lay)``: its columns of ``par`` and ``ipar`` from the
  prepared variant table (``ctx``: ``ensemble.engine.batch.PackContext``);
  ``start_history(hist, u, lay)``: its history at the start;
- the step's force on the fault DOFs q[0:3], added to g (the impulse term of
  ``ensemble.kernels.newmark``) and its Jacobian J, with its extras: ``located_ti`` /
  ``endpoint_ti`` (Taichi, one variant) and ``located_np`` / ``endpoint_np`` (NumPy, a group of
  variants);
- after the step: ``accumulate_ti`` / ``accumulate_np`` (its window counts) and
  ``carry_ti`` / ``carry_np`` (its history);
- the Taichi functions see one variant: ``par``, ``ipar``, ``hist`` and ``stats`` are its
  rows, local vectors that the kernel reads once per launch and writes back at its end, so
  a parameter is ``par[lay.PAR.name]`` and a count ``stats[lay.STATS.name]``;
- ``results(stats, batch, table, lay)``: its columns of the results table.

``lay`` is ``ensemble.kernels.layout`` itself, passed in (so a fault module imports no layout and
the layout can be built from the faults). A third fault (a breathing crack, a coupling
misalignment) is one more such module and one more entry here. The full-order reference
(``ensemble.engine.reference``) writes the laws out once more on purpose, as an independent
check; a new fault's check would be its own.

``MULTIPLIER``: the fault whose normal force carries the augmented-Lagrangian multiplier
lambda_N (``IntegrationSettings.augmented``): it provides ``passes_ti``, ``augment_ti`` and
``release_ti``, which the Newton solve of ``ensemble.kernels.newmark`` calls.
"""

from . import pedestal, rub

FAULTS = (rub, pedestal)  # the order in which their forces are added (bit for bit)
MULTIPLIER = rub
