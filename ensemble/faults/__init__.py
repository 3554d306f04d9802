"""The faults, one module each, and their registry ``FAULTS``.

A fault module holds everything of one fault: its physics (docstring), its NumPy laws and
their Taichi versions, and its declaration, which the engine reads and names no fault:

- **where it acts**: ``DOFS`` (the physical DOFs its force acts on: the nonlinear DOFs),
  ``OBSERVED`` (physical DOFs it reports without acting on them), ``OUTPUTS`` (its output
  DOFs, in the results' order), and ``physical_dofs(model)``, their DOFs in a rotor's full
  model; each rotor's layout (``ensemble.kernels.layout.DofLayout``) places them (``Q``,
  ``N_NL``, ``Q_OUT``), the reduction keeps them physical (``ensemble.engine.rotors.
  fault_dofs``) and a kernel is compiled per layout;
- **where it is**: ``OPTIONAL`` (False: in every rotor; True: only where ``present(spec)``)
  and ``SECTION``, its own rotor-file table (or None), read by ``parse_section(table,
  n_nodes)`` (errors name the key) into ``spec.sections``;
- **its variant parameters**: ``SWITCH`` (the bool column that turns it on, or None),
  ``PARAMETERS`` (``ensemble.faults.parameters.Parameter``: column, SI unit, range),
  ``CHOICES`` (text columns and their values) and ``fill_variants(df, spec, defaults,
  check)``, its defaults in a variant table from the rotor file (``ensemble.engine.variants``);
- **for the step and transient rules**: ``stiffest_springs(table, lin, lay)``, its springs
  (DOF, N/m per row) in its stiffest state, and ``slowest_decay(table, lin, lay)``, None or
  (decay rate per row in 1/s, why, advice) of its slowest state (``ensemble.engine.batch``);
- **its columns in the flat arrays**: ``PAR`` (float parameters), ``IPAR`` (integer
  switches), ``HIST`` (state carried from step to step), ``STATS`` (counts over the
  recorded window), ``EXTRA`` (its values at the end of a step, with ``EXTRA_START``),
  ``RECORD`` (extras kept in the time histories, with their channel names), ``TWIN_SCALED``
  (history values pulled back with a Lyapunov twin's separation); ``pack(table, ctx, par,
  ipar, lay)`` fills its columns of ``par`` and ``ipar`` from the prepared variant table
  (``ctx``: ``ensemble.engine.batch.PackContext``), ``start_history(hist, u, lay)`` its
  history at the start;
- **the step's force** on the fault DOFs q[0:N_NL], added to g (the impulse term of
  ``ensemble.kernels.newmark``) and its Jacobian J, with its extras: ``located_ti`` /
  ``endpoint_ti`` (Taichi, one variant) and ``located_np`` / ``endpoint_np`` (NumPy, a group
  of variants). A law is given the state at the step's start (xo, vo) and its trial end x,
  and the rotor angle ``ang`` = (cos th_n, sin th_n, cos th_n+1, sin th_n+1) at the step's
  two ends, for a law that turns with the rotor;
- after the step: ``accumulate_ti`` / ``accumulate_np`` (its window counts) and
  ``carry_ti`` / ``carry_np`` (its history);
- ``results(stats, batch, table, length, lay)``: its columns of the results table.

A fault without state of its own takes the empty declarations (no history, counts,
extras, slower decay or result columns) from ``ensemble.faults.stateless``.

The Taichi functions see one variant: ``par``, ``ipar``, ``hist`` and ``stats`` are its
rows, local vectors that the kernel reads once per launch and writes back at its end, so a
parameter is ``par[lay.PAR.name]`` and a count ``stats[lay.STATS.name]``. ``lay`` is the
rotor's ``ensemble.kernels.layout.DofLayout`` (the registry's columns and the rotor's
places ``lay.Q.<role>``), passed in, so a fault module imports no layout and the layout can
be built from the faults. The full-order reference (``ensemble.engine.reference``) writes
the rub's and the pedestal's laws out once more on purpose, as an independent check; the
crack's is ROSS (``tests/test_crack.py``).

What a new fault cannot yet change (``docs/architecture.md``, "Adding a fault"): the
source's case names (``ensemble.engine.variants.CASES``) are aliases of the sets of the rub
and the pedestal only (another set goes by its faults' text); the output channels' names
(``ensemble.model.channels``) are those of the rub node and the pedestal's bearing node;
and the Newton solve takes at most ``ensemble.kernels.layout.N_NL_MAX`` fault DOFs.

``MULTIPLIER``: the fault whose normal force carries the augmented-Lagrangian multiplier
lambda_N (``IntegrationSettings.augmented``): it provides ``passes_ti``, ``augment_ti`` and
``release_ti``, which the Newton solve of ``ensemble.kernels.newmark`` calls.
"""

import sys

from ..model import rotor_file
from . import crack, pedestal, rub

FAULTS = (rub, pedestal, crack)  # the order in which their forces are added (bit for bit)
MULTIPLIER = rub


def _sections() -> dict:
    """The rotor-file tables of the registered faults (their ``SECTION``) and parsers."""
    return {f.SECTION: f.parse_section for f in sys.modules[__name__].FAULTS
            if f.SECTION is not None}


rotor_file.provide_sections(_sections)
