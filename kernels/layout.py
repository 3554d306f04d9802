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
  the Newton solve's start (``ensemble.kernels.newton.solve_fault_dofs``);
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


# The Newton solve of ensemble.kernels.newmark is written out over the fault DOFs (its
# Jacobian a local matrix): its compile time grows as N_NL^3.
N_NL_MAX = 10


class DofLayout:
    """Where a rotor's faults act in its reduced coordinates q: the physical DOFs the present
    faults declare, each fault's ``DOFS`` (those its force acts on: the nonlinear DOFs
    q[0:N_NL]) in registry order, then each fault's ``OBSERVED`` (kept physical and
    reported, no force of its own), then the modal coordinates. Two roles at one DOF of
    the rotor (a fault beside another at a node) share its place. For the rub and the
    pedestal: q[0:2] the rub node (y, z), q[2] the pedestal's y_p, q[3:5] the pedestal's
    bearing node (y, z); their names per rotor: ensemble.model.channels.

    ``FAULTS``: the present faults (a registered fault is present in a rotor whose file
    declares it: its ``present(spec)``); ``Q.<role>``: a role's place; ``N_NL``, ``N_PHYS``;
    ``Q_OUT``: the output DOFs (the faults' ``OUTPUTS``); ``FNL``: the carried fault forces.
    Everything else (the columns of the flat arrays: ``PAR``, ``STATS`` ...) is the
    registry's, this module's, so a layout is what the kernel and the faults' laws read as
    ``lay``. A layout is a compile-time constant of the kernel: one is compiled per
    layout (``ensemble.kernels.newmark.revolution``)."""

    def __init__(self, faults: tuple, places: tuple[tuple[str, int], ...], n_nl: int,
                 n_phys: int):
        self.FAULTS = faults
        self.key = (tuple(f.NAME for f in faults), places, n_nl, n_phys)
        self.Q = Columns()  # role -> place (roles at one rotor DOF share it)
        for name, place in places:
            setattr(self.Q, name, place)
            self.Q.names.append(name)
        self.Q.n = n_phys
        self.N_NL, self.N_PHYS = n_nl, n_phys
        if n_nl > N_NL_MAX:
            raise ValueError(f"layout: the faults declare {n_nl} DOFs with a force; the "
                             f"Newton solve of ensemble.kernels.newmark takes at most "
                             f"{N_NL_MAX}")
        self.Q_OUT = tuple(getattr(self.Q, name) for f in faults for name in f.OUTPUTS)
        self.N_OUT = len(self.Q_OUT)
        self.Q_RUB_Y, self.Q_RUB_Z, self.Q_PED = self.Q.rub_y, self.Q.rub_z, self.Q.yp
        self.FNL = Columns((("g", n_nl), ("g1", n_nl), ("g2", n_nl)))  # g_n, g_n-1, g_n-2
        self.FNL_STEPS = (self.FNL.g, self.FNL.g1, self.FNL.g2)  # their first columns

    def __getattr__(self, name):  # the registry's columns and constants
        try:
            return globals()[name]
        except KeyError:
            raise AttributeError(name) from None

    def __reduce__(self):  # (a fault is a module: a layout travels as its key)
        return _from_key, (self.key,)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, DofLayout) and self.key == other.key

    def __repr__(self) -> str:
        return f"DofLayout({self.key})"


def dof_layout(roles: dict, faults: tuple = FAULTS) -> DofLayout:
    """The layout of a rotor whose present ``faults`` (registry order) put their roles at
    the rotor DOFs ``roles`` (role -> full-model DOF: each fault's ``physical_dofs``):
    places in the order of the module doc, one per distinct rotor DOF."""
    order = [r for f in faults for r in f.DOFS] + [r for f in faults for r in f.OBSERVED]
    place: dict[int, int] = {}
    for r in order:
        place.setdefault(roles[r], len(place))
    n_nl = len({roles[r] for f in faults for r in f.DOFS})
    lay = DofLayout(tuple(faults), tuple((r, place[roles[r]]) for r in order), n_nl,
                    len(place))
    if "DEFAULT" in globals() and lay.N_OUT != DEFAULT.N_OUT:  # STATS and REC hold N_OUT
        raise ValueError("layout: a fault that is present in some rotors only declares no "
                         "OUTPUTS of its own")
    return lay


def _from_key(key) -> DofLayout:
    names, places, n_nl, n_phys = key
    by_name = {f.NAME: f for f in FAULTS}
    return DofLayout(tuple(by_name[n] for n in names), places, n_nl, n_phys)


def retained_dofs(roles: dict, lay: DofLayout) -> list[int]:
    """The full-model DOFs at q[0:N_PHYS] of ``lay``, in place order (what the reduction
    keeps physical)."""
    at = {getattr(lay.Q, r): roles[r] for r in lay.Q.names}
    return [at[i] for i in range(lay.N_PHYS)]


# The layout of the rub and the pedestal alone, each on DOFs of its own: the module's
# names below are its (the columns of the flat arrays do not depend on the layout, and a
# rotor's batch carries its own layout: ensemble.engine.rotors).
DEFAULT = dof_layout({r: i for i, r in enumerate(
    dict.fromkeys(r for f in FAULTS if not f.OPTIONAL for r in (*f.DOFS, *f.OBSERVED)))},
    tuple(f for f in FAULTS if not f.OPTIONAL))
Q, N_NL, N_PHYS, Q_OUT, N_OUT = DEFAULT.Q, DEFAULT.N_NL, DEFAULT.N_PHYS, DEFAULT.Q_OUT, \
    DEFAULT.N_OUT
Q_RUB_Y, Q_RUB_Z, Q_PED = DEFAULT.Q_RUB_Y, DEFAULT.Q_RUB_Z, DEFAULT.Q_PED
FNL, FNL_STEPS = DEFAULT.FNL, DEFAULT.FNL_STEPS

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
# (ensemble.kernels.newton.solve_fault_dofs)
FIRST_TOL = 1e-2
