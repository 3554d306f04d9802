"""Column layout of the flat per-variant arrays the kernels read and write.

Every layout is numbered from tuples of names: the engine's own columns first, then each
fault's (``ensemble.faults.FAULTS``, in registry order), so a fault brings its columns with
it and nobody counts them by hand. ``PAR.dt`` is the column of the step in ``par``; inside
a Taichi function it is a compile-time constant like any Python integer.

- ``par``: float64 (V, PAR.n), the scalars of each variant;
- ``ipar``: int32 (V, IPAR.n), its switches and counts;
- ``hist``: float64 (V, HIST.n), fault state carried from step to step;
- ``fnl``: float64 (V, FNL.n), the fault forces g on q[0:N_NL] of the last three steps
  (``FNL.g`` the last, then ``g1``, ``g2``): the carried f_n of the endpoint treatment, and
  the Newton solve's start (``ensemble.kernels.newmark.solve_fault_dofs``);
- ``stats``: float64 (V, STATS.n): the engine's Newton and divergence counts (always), the
  running minimum and maximum of the output DOFs and the faults' counts (over the recorded
  window, ``acc`` = 1; they restart with each window);
- ``extra``: the faults' values at the end of a step (a local vector of the kernel; EXTRA_START
  before any fault acts);
- ``rec``: float64 (R, samples_per_rev, REC.n), one revolution of history per recorded
  variant: the output DOFs, then the faults' recorded values (``RECORD``).
"""

from ensemble.faults import FAULTS


class Columns:
    """Named columns of one flat array, numbered in the order given. A name may come with a
    count, ``("min", 5)``: a block of 5 columns starting at ``.min``."""

    def __init__(self, *groups: tuple):
        self.names: list[str] = []
        i = 0
        for group in groups:
            for item in group:
                name, count = item if isinstance(item, tuple) else (item, 1)
                if hasattr(self, name):
                    raise ValueError(f"layout: column {name!r} declared twice")
                setattr(self, name, i)
                self.names.append(name)
                i += count
        self.n = i

    def __repr__(self) -> str:
        return f"Columns({', '.join(f'{k}={getattr(self, k)}' for k in self.names)})"


# Reduced coordinates: first the physical DOFs the faults declare, each fault's DOFS (those
# its force acts on: the nonlinear DOFs q[0:N_NL]), then each fault's OBSERVED (kept
# physical and reported, no force of its own: the y, z of the node whose bearing sits on the
# pedestal), in registry order; then the modal coordinates. For the rub and the pedestal:
# q[0:2] the rub node (y, z), q[2] the pedestal y_p, q[3:5] the pedestal's bearing node (y, z);
# their names per rotor: ensemble.model.channels; their rotor DOFs: each fault's
# ``physical_dofs``.
Q = Columns(*(f.DOFS for f in FAULTS), *(f.OBSERVED for f in FAULTS))
N_NL = sum(len(f.DOFS) for f in FAULTS)  # the nonlinear DOFs q[0:N_NL]
N_PHYS = Q.n  # the physical DOFs q[0:N_PHYS]
# The Newton solve of ensemble.kernels.newmark is written out over the fault DOFs (its
# Jacobian a local matrix): its compile time grows as N_NL^3.
N_NL_MAX = 8
if N_NL > N_NL_MAX:
    raise ValueError(f"layout: the faults declare {N_NL} DOFs with a force; the Newton solve "
                     f"of ensemble.kernels.newmark takes at most {N_NL_MAX}")
Q_OUT = tuple(getattr(Q, name) for f in FAULTS for name in f.OUTPUTS)  # the output DOFs
N_OUT = len(Q_OUT)
Q_RUB_Y, Q_RUB_Z, Q_PED = Q.rub_y, Q.rub_z, Q.yp  # (read by the engine and the faults)
FNL = Columns((("g", N_NL), ("g1", N_NL), ("g2", N_NL)))  # g_n, g_n-1, g_n-2 on q[0:N_NL]
FNL_STEPS = (FNL.g, FNL.g1, FNL.g2)  # first columns of g_n, g_n-1, g_n-2

# The engine's own columns.
ENGINE_PAR = ("omega", "dt", "newton_tol", "div_limit")
ENGINE_IPAR = ("steps", "rec", "decim", "active", "max_it", "acc", "switch",
               "op",  # op: the row of the shared step operators P1, P2, H (speed and step)
               "revs",  # revs: revolutions of this variant in the next launch
               "angles")  # angles: its first row in the rotor-angle table (.rotor_angle)
ENGINE_STATS = ("steps", "newton_fail", "newton_max_it", "diverged", "newton_iters",
                "all_steps", ("min", N_OUT), ("max", N_OUT))  # min/max: in Q_OUT order
ENGINE_REC = tuple(name for f in FAULTS for name in f.OUTPUTS)  # the output DOFs, Q_OUT order

PAR = Columns(ENGINE_PAR, *(f.PAR for f in FAULTS))
IPAR = Columns(ENGINE_IPAR, *(f.IPAR for f in FAULTS))
HIST = Columns(*(f.HIST for f in FAULTS))
STATS = Columns(ENGINE_STATS, *(f.STATS for f in FAULTS))
EXTRA = Columns(*(f.EXTRA for f in FAULTS))
EXTRA_START = tuple(float(v) for f in FAULTS for v in f.EXTRA_START)
RECORD = tuple(r for f in FAULTS for r in f.RECORD)  # (extra name, history channel name)
REC = Columns(ENGINE_REC, tuple(name for name, _ in RECORD))
RECORD_EXTRA = tuple(getattr(EXTRA, name) for name, _ in RECORD)  # their columns in extra
# The window's counts (reset with each new window): the engine's recorded steps, the
# faults' counts; the min/max block is reset separately (to +-inf).
WINDOW_STATS = tuple(getattr(STATS, s) for s in ("steps", *(n for f in FAULTS for n in f.STATS)))
# History values pulled back with a twin's separation (ensemble.engine.driver).
TWIN_SCALED = tuple(getattr(HIST, h) for f in FAULTS for h in f.TWIN_SCALED)

# I_SWITCH: how a step treats the switches of the fault laws (IntegrationSettings.switching)
SWITCH_ENDPOINT, SWITCH_LOCATED = 0, 1

# Newton: smallest fraction of a step tried by the backtracking before a new full step
BACKTRACK_MIN = 1e-3
# Newton: the start (extrapolated forces) is accepted within FIRST_TOL x the tolerance only
# (ensemble.kernels.newmark.solve_fault_dofs)
FIRST_TOL = 1e-2
