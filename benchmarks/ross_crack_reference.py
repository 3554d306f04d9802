r"""Reference responses of the default rotor with a breathing crack, from ROSS.

    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 \
        /work/rossvenv/bin/python benchmarks/ross_crack_reference.py [--out PATH] [--quick]

(any Python with ``ross`` 2.3 installed; ROSS stays out of the project's dependencies; the
project is found through this file's folder, and only ``ensemble.model`` is imported, which
needs numpy, scipy and pandas). On one core it takes 4 to 7 minutes (6.5 on a busy 2-core
machine). ``--quick`` integrates 0.5 s only and writes nothing (a smoke test).

What it computes. The built-in default rotor is built in ROSS by ``ross_rotor`` of
``benchmarks/ross_reference.py`` (Timoshenko shaft elements, rigid discs, the bearings,
the right pedestal as a point mass on its base spring). A Mayes breathing crack of depth
ratio 0.3 (crack depth / diameter; ROSS allows up to 0.5) sits on the shaft element whose
right node is the rub node: project element 22 (nodes 22-23), ROSS element n = 21. The
rotor is integrated from rest at t = 0 with the rotor file's unbalance (both discs) and the
weight (ROSS's ``gravitational_force``, as ``Crack.run`` does) by ROSS's Newmark scheme
(average acceleration), directly (no model reduction: a run takes seconds), over a whole
number of revolutions, at least 18 / sigma (sigma = xi omega of the first modes, 7.0 1/s:
the start transient is then ~1e-8 of the response). At 840 r/min (half the first critical
speed: the crack's 2x is resonant) and 1344 r/min (0.8 x 1680) it takes the mean (0x) and
the 1x, 2x and 3x harmonics of y and z at the crack's right node (project node 23, ROSS
node 22) by a DFT over the last 8 revolutions, x = A cos(k Omega t + phase) with t from the
start (shaft angle Omega t). The 8 revolutions before give the same harmonics to
``window_agreement`` (below 1e-3 required; 2e-5 found). Depth ratio 0 on the same code path
(the crack force then vanishes in bending) gives the uncracked rotor; beside it the project's
own linear solution (``ensemble.model``: static deflection K \ F_g, harmonic unbalance
response) is written, so that a model difference without the crack can be told from the
crack's. Output: ``tests/data/ross_crack_reference.json``, a table and a RESULT line.

Two time schemes. ROSS's ``Crack.run`` (what ``Rotor.run_crack`` calls) puts the crack
force (K_elem - K_crack(Omega t)) u on the load side with u of the previous step: first
order in dt, and far from converged at 256 steps per revolution (2x of y 18 % low at 840
r/min, 14 % at 1344, 0x and 1x 0.5 to 3 % off). The reference values (``results[].y, .z``)
therefore come from the "implicit" scheme: the same ROSS matrices, loads, crack matrices and
``ross.utils.newmark``, the cracked element put in the stiffness of each new step, second
order; at 1024 steps per revolution they change by 3e-4 from 512 (so ~1e-4 from dt -> 0).
``run_crack`` as shipped is run too, at 256, 2048 and 4096 steps per revolution, and its
first-order extrapolation 2 X(4096) - X(2048) agrees with the reference to 2e-4: both
schemes converge to the same answer (``results[].run_crack_as_shipped``).

Frames. Project y (vertical, weight along -y) is ROSS y. The project's shaft turns from +y
towards +z, ROSS's from +x towards +y, so project z = -(ROSS x) (and project x, axial, =
ROSS z). With that sign the unbalance at project phase 0 is ROSS phase 90 deg, and every z
here is the project's z. The uncracked ROSS 1x matches the project's harmonic response in
amplitude and phase (1e-5, 0.01 deg) only with this sign; ``benchmarks/ross_reference.py``
says "z = ROSS x", the same for its sign-blind critical speeds.

Damping. ROSS's ``DiskElement`` and ``PointMass`` take no Rayleigh coefficients and its
shaft elements' ``alpha``/``beta`` damp the shaft alone, so the project's damping goes to
ROSS as one matrix: ``ProjectDampedRotor`` (a ``ross.Rotor`` subclass) returns ``C = alpha M
+ beta K + C_d`` from ``C()``, with M, K of the whole ROSS model (shaft, discs, bearings,
pedestal mass and base spring), alpha and beta of ``RotorModel(spec)`` (xi = 0.04 at 1680
and 6450 r/min, beta on the structure) and C_d the rotor file's dashpots (bearings c_y,
c_z; the pedestal's c_base): the project's ``C = alpha M + beta K + C_bearing + C_base``.
``run_modal`` and the time integration both read ``C()``. Check, printed and stored: the
damped first forward mode at 1680 r/min, 1678.655 r/min and xi = 0.040040 in both codes;
the four lowest modes at standstill agree to 0.01 r/min and 1e-5 in xi.

What differs between ROSS's model and the project's:
- ROSS has 6 DOF per node (axial and torsion too) and the pedestal a 3-DOF point mass held
  in x (project z) by a 1e15 N/m spring where the project's bearing goes to ground; the
  project has 4 DOF per node and one vertical pedestal DOF. No load reaches the axial or
  torsional DOFs; ROSS's cracked element matrix has zeros there (its crack frees the
  element axially and in torsion), which changes nothing here.
- alpha M + beta K damps ROSS's axial and torsional DOFs too and adds beta x 1e15 to the
  pedestal's x link (a rigid support either way): no effect on the lateral motion.
- Gravity is on (ROSS's crack runs always add it), g = 9.8065 m/s^2 (ROSS) where
  ``ensemble.engine`` uses 9.80665 (the sag differs by 1.5e-5); the project's default is
  gravity off, so compare with gravity on.
- The crack law is ROSS's Mayes law, a breathing prescribed by the shaft angle (closed at
  Omega t = 0, open at 180 deg), not opened by the actual deflection; ``LAW`` and the
  JSON's ``crack`` say it fully (a rank-one drop of the element's tip stiffness per bending
  plane, with ROSS's numbers and matrices at three angles).
- ``Crack._get_coefficient`` of ROSS 2.3.0 fails with pandas 3 (``pd.eval`` of a Series):
  ``PatchedCrack`` reads the same Papadopoulos row (a/R = 0.6) with ``ast.literal_eval``.

Tolerance for a comparison. Without the crack ROSS and the project agree to 1e-5 (static
sag, 1x amplitude and phase), and the reference's own step error is ~1e-4, so what a
comparison must allow is the other code's own error: about 1 % on the 0x, 1x and 2x
amplitudes of the cracked rotor (3 % on the 3x) and 1 deg on the 1x and 2x phases, if its
crack force is implicit or well resolved in time; a crack force lagging one step, as in
``run_crack``, needs some 4000 steps per revolution for 1 % on the 2x. The 2x at 840 r/min
sits on a resonance (Q ~ 12): a relative frequency difference d between the codes moves it
by up to ~25 d, negligible here (d ~ 1e-6). The uncracked rotor's 2x and 3x (~1e-12 m) and
z's 0x (~1e-9 m) are numerical noise: compare them as "below 1e-3 of the 1x", not in value.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for p in (str(ROOT), str(HERE)):
    if p not in sys.path:
        sys.path.insert(0, p)

RPM = 2 * np.pi / 60
SPEEDS_RPM = (840.0, 1344.0)
DEPTH_RATIO = 0.3
CRACK_MODEL = "Mayes"
PROJECT_ELEMENT = 22  # 1-based, joins nodes 22 and 23 (the rub node)
STEPS_PER_REV = 1024  # the implicit scheme (the reference values)
SHIPPED_STEPS_PER_REV = (256, 2048, 4096)  # run_crack as shipped, first order in dt
WINDOW_REVS = 8
DECAY_FACTOR = 18.0  # run at least 18 / sigma: exp(-18) ~ 1.5e-8 of the start transient
OUT = ROOT / "tests" / "data" / "ross_crack_reference.json"
ROTOR_FILE = ROOT / "ensemble" / "data" / "default_rotor.toml"


# -- ROSS model with the project's damping ------------------------------------------------
def project_damped_rotor(spec):
    """The ROSS rotor of ``spec`` with C = alpha M + beta K + the rotor file's dashpots."""
    import ross as rs
    from ross_reference import ross_rotor

    from ensemble.model.assembly import RotorModel

    class ProjectDampedRotor(rs.Rotor):
        """A ross.Rotor whose damping matrix is a given constant matrix."""

        def C(self, frequency=None):  # noqa: N802 (ROSS's name)
            return self.C_project.copy()

    rotor = ross_rotor(spec)
    model = RotorModel(spec)
    if model.spec.damping.beta_on != "structure":
        raise SystemExit("this reference is made for beta_on = 'structure'")
    nd = rotor.number_dof
    M, K = rotor.M(), rotor.K(0)
    Cd = np.zeros_like(M)
    peds = {p.name: k for k, p in enumerate(spec.pedestals)}
    n_nodes = spec.shaft.n_nodes
    for b in spec.bearings:
        ix, iy = nd * (b.node - 1), nd * (b.node - 1) + 1
        if b.pedestal is None:
            _dashpot(Cd, ix, None, b.c_z)
            _dashpot(Cd, iy, None, b.c_y)
        else:
            link = n_nodes + peds[b.pedestal]
            _dashpot(Cd, ix, nd * link, b.c_z)  # the link's x is held by 1e15 N/m
            _dashpot(Cd, iy, nd * link + 1, b.c_y)
    for p in spec.pedestals:
        _dashpot(Cd, nd * (n_nodes + peds[p.name]) + 1, None, p.c_base)
    C_in = np.array(rotor.C(0))
    if np.abs(C_in).max() > 0:
        raise SystemExit("ross_rotor now has damping of its own; revisit this script")
    rotor.__class__ = ProjectDampedRotor
    rotor.C_project = model.alpha * M + model.beta * K + Cd
    return rotor, model


def _dashpot(C, i, j, c):
    C[i, i] += c
    if j is not None:
        C[j, j] += c
        C[i, j] -= c
        C[j, i] -= c


def patched_crack_class():
    from ross.faults.crack import Crack

    class PatchedCrack(Crack):
        """ROSS's Crack; the Papadopoulos table read without pd.eval (fails on pandas 3)."""

        def _get_coefficient(self, coeff):
            rows = np.array([ast.literal_eval(s) for s in self.coefficient_data[coeff]])
            ind = np.where(rows[:, 1] >= self.depth_ratio * 2)[0]
            nu = self.shaft_elem.material.Poisson
            E = self.shaft_elem.material.E
            radius = self.shaft_elem.odl / 2
            self.table_row = getattr(self, "table_row", {})
            self.table_row[coeff] = [float(rows[ind[0], 0]), float(rows[ind[0], 1])]
            return rows[ind[0], 0] * (1 - nu**2) / (E * radius**3)

    return PatchedCrack


# -- the crack law, checked against ROSS's matrices ---------------------------------------
BENDING = ("x_0", "y_0", "alpha_0", "beta_0", "x_1", "y_1", "alpha_1", "beta_1")


def crack_law(crack, ap):
    """K_elem - K_crack(ap) on the element's bending DOFs (order ``BENDING``), rebuilt from
    ko, kcx, kcz as a rank-one drop per plane; raises if it differs from ROSS's matrices."""
    ko, kcx, kcz = crack.Ko[0, 0], crack.Kc[0, 0], crack.Kc[1, 1]
    L = crack.shaft_elem.L
    ke = 0.5 * (ko + kcx) + 0.5 * (ko - kcx) * np.cos(ap)
    kn = 0.5 * (ko + kcz) + 0.5 * (ko - kcz) * np.cos(ap)
    c, s = np.cos(ap), np.sin(ap)
    kt_x = c * c * ke + s * s * kn  # ROSS x plane (project z)
    kt_y = s * s * ke + c * c * kn  # ROSS y plane (project y)
    tx = np.zeros(8)
    ty = np.zeros(8)
    tx[[0, 3, 4]] = (-1.0, -L, 1.0)  # x1 - x0 - L beta0
    ty[[1, 2, 5]] = (-1.0, L, 1.0)  # y1 - y0 + L alpha0
    mine = (ko - kt_x) * np.outer(tx, tx) + (ko - kt_y) * np.outer(ty, ty)
    m = crack.shaft_elem.dof_mapping()
    idx = [m[k] for k in BENDING]
    ross = (crack.K_elem - crack.mayes(ap))[np.ix_(idx, idx)]
    err = np.abs(mine - ross).max() / np.abs(crack.K_elem).max()
    if err > 1e-9:
        raise SystemExit(f"crack law rebuilt differs from ROSS's by {err:.2e}")
    return ross, float(kt_x), float(kt_y)


# -- modes ---------------------------------------------------------------------------------
def ross_modes(rotor, speed_rpm, n=8):
    """Damped modes of ROSS's state matrix: (f_Hz, damping ratio, whirl) lowest first."""
    modal = rotor.run_modal(speed=speed_rpm * RPM, num_modes=2 * n + 8)
    wd, xi = np.asarray(modal.wd), np.asarray(modal.damping_ratio)
    whirl = [str(w) for w in np.asarray(modal.whirl_direction())]
    order = np.argsort(wd)
    return [(wd[i] / (2 * np.pi), float(xi[i]), whirl[i]) for i in order[:n]]


def project_modes(model, speed_rpm, n=8):
    from ensemble.model.modal import modes

    m = modes(model.matrices(), speed_rpm, damped=True)
    return [(float(m.freq_hz[i]), float(m.damping_ratio[i]), m.whirl[i])
            for i in range(min(n, len(m.freq_hz)))]


def first_forward(modes_list):
    return next(m for m in modes_list if m[2].lower().startswith("f"))


# -- time response -------------------------------------------------------------------------
def harmonics(t, x, omega, n_win):
    """0x mean and complex 1x, 2x, 3x (x = |X| cos(k Omega t + arg X)) of the last n_win
    samples (a whole number of revolutions)."""
    tt, xx = t[-n_win:], x[-n_win:]
    out = {0: float(np.mean(xx))}
    for k in (1, 2, 3):
        out[k] = complex(2.0 / n_win * np.sum(xx * np.exp(-1j * k * omega * tt)))
    return out


def run_speed(rotor, spec, crack_cls, depth, speed_rpm, n_rev, spr, scheme="implicit"):
    """One time response from rest; harmonics of y, z at the crack's right node.

    scheme "run_crack": ROSS's ``Crack.run`` as shipped (what ``Rotor.run_crack`` calls):
    the crack force (K_elem - K_crack(ap)) u from the previous step's u on the load side,
    first order in dt. scheme "implicit": the same matrices, loads and ``ross.utils.newmark``,
    with the cracked element in the stiffness of the new step (K - K_elem + K_crack(ap)),
    second order in dt.
    """
    from ross.utils import newmark

    omega = speed_rpm * RPM
    dt = 2 * np.pi / omega / spr
    t = np.arange(n_rev * spr + 1) * dt
    nodes = [d.node - 1 for d in spec.discs]
    mags = [d.unbalance for d in spec.discs]
    phases = [np.deg2rad(d.unbalance_phase_deg) + np.pi / 2 for d in spec.discs]  # ROSS phase
    crack = crack_cls(rotor, PROJECT_ELEMENT - 1, depth, CRACK_MODEL)
    t0 = time.perf_counter()
    if scheme == "run_crack":
        yout = crack.run(nodes, mags, phases, omega, t).yout
    else:
        F, ang, _, _ = rotor.unbalance_force_over_time(nodes, mags, phases, omega, t,
                                                       return_all=True)
        F_t = np.ascontiguousarray((F + rotor.gravitational_force()[:, np.newaxis]).T)
        M, C, K = rotor.M(), rotor.C(omega) + rotor.G() * omega, rotor.K(omega)
        ix = np.ix_(crack.dofs, crack.dofs)

        def system(step, **_state):
            K_t = K.copy()
            K_t[ix] -= crack.K_elem - crack._crack_model(ang[step])
            return M, C, K_t, F_t[step]

        yout = newmark(system, t, rotor.ndof)
    wall = time.perf_counter() - t0
    node = PROJECT_ELEMENT  # ROSS node of project node 23
    nd = rotor.number_dof
    y = yout[:, nd * node + 1]
    z = -yout[:, nd * node + 0]  # project z = -(ROSS x)
    win = WINDOW_REVS * spr
    out, cplx = {}, {}
    agree = 0.0
    for name, sig in (("y", y), ("z", z)):
        last = harmonics(t, sig, omega, win)
        prev = harmonics(t[:-win], sig[:-win], omega, win)
        for k in (1, 2):  # a harmonic below 1e-3 of the 1x is judged against the 1x
            ref = abs(last[k]) if abs(last[k]) >= 1e-3 * abs(last[1]) else abs(last[1])
            agree = max(agree, abs(last[k] - prev[k]) / ref)
        if name == "y":
            agree = max(agree, abs(last[0] - prev[0]) / abs(last[0]))
        cplx[name] = last
        out[name] = _row(last)
    return out, float(agree), wall, t[-1], dt, cplx


def _row(h):
    return {"0x_m": float(h[0]),
            "1x_m": abs(h[1]), "1x_phase_deg": float(np.degrees(np.angle(h[1]))),
            "2x_m": abs(h[2]), "2x_phase_deg": float(np.degrees(np.angle(h[2]))),
            "3x_m": abs(h[3]), "3x_phase_deg": float(np.degrees(np.angle(h[3])))}


def _change(a, b):
    """Relative change of amplitudes, change of phases (deg), from row a to row b."""
    out = {}
    for d in ("y", "z"):
        for k in ("0x_m", "1x_m", "2x_m", "3x_m"):
            out[f"{d}_{k}"] = abs(b[d][k] - a[d][k]) / abs(b[d][k])
        for k in ("1x_phase_deg", "2x_phase_deg", "3x_phase_deg"):
            out[f"{d}_{k}"] = abs((b[d][k] - a[d][k] + 180) % 360 - 180)
    return out


def project_linear(model, speed_rpm, node):
    """The project's linear solution at ``node``: static y under gravity, 1x of y and z."""
    from ensemble.model.harmonic import unbalance_response

    g = np.zeros(model.n_dof)
    g[0 : 4 * model.n_nodes : 4] = -9.8065  # ROSS's g (ensemble.engine uses its G_ACCEL)
    g[4 * model.n_nodes :] = -9.8065
    q = np.linalg.solve(model.K, model.M @ g)
    U = unbalance_response(model.matrices(), model.unbalance, [speed_rpm * RPM])[0]
    iy, iz = model.dof(node, "y"), model.dof(node, "z")
    return {"y": {"0x_m": float(q[iy]), "1x_m": float(abs(U[iy])),
                  "1x_phase_deg": float(np.degrees(np.angle(U[iy])))},
            "z": {"1x_m": float(abs(U[iz])), "1x_phase_deg": float(np.degrees(np.angle(U[iz])))}}


# -- main ----------------------------------------------------------------------------------
def check_damping(rotor, model):
    """Print ROSS's damped modes beside the project's; return them and the slowest decay."""
    print(f"project Rayleigh: alpha = {model.alpha:.6g} 1/s, beta = {model.beta:.6g} s")
    r_still, p_still = ross_modes(rotor, 0.0, 4), project_modes(model, 0.0, 4)
    r_1680, p_1680 = ross_modes(rotor, 1680.0), project_modes(model, 1680.0)
    rf, pf = first_forward(r_1680), first_forward(p_1680)
    print("standstill, lowest modes (r/min, xi): ROSS "
          + ", ".join(f"{f * 60:.2f} {x:.5f}" for f, x, _ in r_still) + "; project "
          + ", ".join(f"{f * 60:.2f} {x:.5f}" for f, x, _ in p_still))
    print(f"1680 r/min, first forward mode: ROSS {rf[0] * 60:.3f} r/min xi {rf[1]:.6f}; "
          f"project {pf[0] * 60:.3f} r/min xi {pf[1]:.6f}")
    sigma = min(2 * np.pi * f * x / math.sqrt(1 - x * x) for f, x, _ in r_1680[:4])
    record = {
        "check_1680rpm_first_forward": {"ross_rpm": rf[0] * 60, "ross_xi": rf[1],
                                        "project_rpm": pf[0] * 60, "project_xi": pf[1]},
        "check_standstill_lowest": {"ross_rpm_xi": [[f * 60, x] for f, x, _ in r_still],
                                    "project_rpm_xi": [[f * 60, x] for f, x, _ in p_still]},
    }
    return record, sigma


def crack_constants(rotor, crack_cls):
    """The crack's law and numbers, checked against ROSS's matrices (JSON ``crack``)."""
    crack = crack_cls(rotor, PROJECT_ELEMENT - 1, DEPTH_RATIO, CRACK_MODEL)
    el = crack.shaft_elem
    laws = {}
    for name, a in (("0", 0.0), ("pi/2", np.pi / 2), ("pi", np.pi)):
        dK, ktx, kty = crack_law(crack, a)
        laws[name] = {"K_elem_minus_K_crack": dK.tolist(), "kt_ross_x_plane": ktx,
                      "kt_ross_y_plane": kty}
    crack_law(crack_cls(rotor, PROJECT_ELEMENT - 1, 0.0, CRACK_MODEL), 1.0)  # depth 0: zero
    ko, kcx, kcz = float(crack.Ko[0, 0]), float(crack.Kc[0, 0]), float(crack.Kc[1, 1])
    print(f"crack element {PROJECT_ELEMENT} (ROSS {el.n}): L = {el.L:.6g} m, "
          f"d = {el.odl:.6g} m; ko = {ko:.6e}, kcx = {kcx:.6e}, kcz = {kcz:.6e} N/m "
          f"({1 - kcx / ko:.4f}, {1 - kcz / ko:.4f} below ko)")
    return {
        "element": PROJECT_ELEMENT, "nodes": [PROJECT_ELEMENT, PROJECT_ELEMENT + 1],
        "ross_element": int(el.n), "depth_ratio": DEPTH_RATIO, "model": CRACK_MODEL,
        "L_m": float(el.L), "diameter_m": float(el.odl), "E_Pa": float(el.material.E),
        "nu": float(el.material.Poisson), "G_Pa": float(el.material.G_s),
        "Ie_m4": float(el.Ie), "phi_shear": float(el.phi),
        "papadopoulos_row": dict(crack.table_row),
        "papadopoulos_scale": ("[value, a/R] of ROSS's PAPADOPOULOS.csv, the first row with "
                               "a/R >= 2 depth_ratio; compliance = value (1 - nu^2) / (E R^3),"
                               " R = d / 2"),
        "ko_N_per_m": ko, "kcx_N_per_m": kcx, "kcz_N_per_m": kcz,
        "kcx_over_ko": kcx / ko, "kcz_over_ko": kcz / ko,
        "Ko": crack.Ko.tolist(), "Kc": crack.Kc.tolist(),
        "Ko_Kc_dofs": ("the element as a cantilever, its right end: [x, y, rotation about x, "
                       "rotation about y] (ROSS); Ko = inv(Co), Co the Timoshenko tip "
                       "compliance (co1 = L^3 (1 + phi/4) / 3, co2 = L^2 / 2, co3 = L, over "
                       "E Ie); Kc = inv(Co + [[0, 0], [0, [[c55, c45], [c45, c44]]]])"),
        "law": LAW,
        "law_matrices_at_ap": laws,
        "law_matrices_dofs": list(BENDING),
    }


LAW = (
    "ROSS Mayes (faults/crack.py): with ap = Omega t (ROSS's shaft angle, from +x to +y), "
    "ke = (ko + kcx)/2 + (ko - kcx)/2 cos(ap), kn = (ko + kcz)/2 + (ko - kcz)/2 cos(ap); "
    "Kr = T^T diag(ke, kn) T, T = [[cos ap, sin ap], [-sin ap, cos ap]]; only Kr[0,0] = "
    "cos^2 ke + sin^2 kn (ROSS x plane = project z plane) and Kr[1,1] = sin^2 ke + cos^2 kn "
    "(ROSS y plane = project y plane) are used, each as the element's cantilever tip "
    "stiffness kt of its plane; the coupling Kr[0,1] and all other entries stay uncracked. "
    "So K_elem - K_crack = (ko - kt) t t^T per bending plane with t . u = delta = "
    "u_right - u_left - L (du/dx at the left node): ROSS x1 - x0 - L beta0 and y1 - y0 + L "
    "alpha0; in the project y23 - y22 - L theta_z22 (kt = sin^2 ke + cos^2 kn) and z23 - "
    "z22 + L theta_y22 (kt = cos^2 ke + sin^2 kn), theta_z = dy/dx, -theta_y = dz/dx, with "
    "ap = Omega t the project's shaft angle too (the unbalance at phase 0 points at Omega t "
    "from +y towards +z, the crack's e axis at Omega t - 90 deg). Closed (kt = ko) at ap = 0 "
    "mod 2 pi, open (ke = kcx, kn = kcz) at ap = pi. The crack's stiffness is independent of "
    "the deflection (no sag-driven opening): a prescribed breathing with the shaft angle.")


def _shipped_runs(rotor, spec, crack_cls, speed, n_rev, spr_list, ref):
    """run_crack as shipped at each steps-per-rev, and the first-order dt -> 0 estimate."""
    shipped, cplx = {}, {}
    for k in spr_list:
        v, a, wall, _, _, c = run_speed(rotor, spec, crack_cls, DEPTH_RATIO, speed, n_rev, k,
                                        scheme="run_crack")
        shipped[str(k)] = {"y": v["y"], "z": v["z"], "window_agreement": a,
                           "change_to_reference": _change(v, ref)}
        cplx[k] = c
        print(f"  {speed:.0f} r/min cracked, run_crack as shipped, {k} steps/rev: "
              f"{wall:.1f} s, 2x of y {v['y']['2x_m'] * 1e6:.4f} um")
    if len(spr_list) >= 2:
        k1, k2 = spr_list[-2], spr_list[-1]
        ext = {d: _row({h: 2 * cplx[k2][d][h] - cplx[k1][d][h] for h in range(4)})
               for d in ("y", "z")}
        shipped["extrapolated"] = {"from": [k1, k2], "y": ext["y"], "z": ext["z"],
                                   "change_to_reference": _change(ext, ref)}
    return shipped


def time_responses(rotor, spec, model, crack_cls, t_need, spr, quick):
    results = []
    for speed in SPEEDS_RPM:
        n_rev = WINDOW_REVS * math.ceil(t_need * speed / 60 / WINDOW_REVS)
        n_rev = max(n_rev, 2 * WINDOW_REVS)
        for depth in (DEPTH_RATIO, 0.0):
            vals, agree, wall, t_end, dt, _ = run_speed(rotor, spec, crack_cls, depth, speed,
                                                         n_rev, spr)
            row = {"speed_rpm": speed, "gamma": speed / model.omega_n1_rpm,
                   "cracked": depth > 0, "depth_ratio": depth, "node": spec.rub.node,
                   "ross_node": spec.rub.node - 1, "y": vals["y"], "z": vals["z"],
                   "window_agreement": agree, "scheme": "implicit", "steps_per_rev": spr,
                   "revolutions": n_rev, "t_end_s": t_end, "dt_s": dt,
                   "wall_s": round(wall, 1)}
            print(f"  {speed:.0f} r/min depth {depth}, implicit, {spr} steps/rev: "
                  f"{wall:.1f} s, window agreement {agree:.1e}")
            if depth == 0:
                row["project_linear"] = project_linear(model, speed, spec.rub.node)
            elif not quick:
                half, _, wall, *_ = run_speed(rotor, spec, crack_cls, depth, speed, n_rev,
                                              spr // 2)
                ch = row["step_change_from_half_steps"] = _change(half, vals)
                print(f"  {speed:.0f} r/min cracked, implicit, {spr // 2} steps/rev: "
                      f"{wall:.1f} s, 2x of y changes {ch['y_2x_m']:.1e}")
            if depth > 0:
                row["run_crack_as_shipped"] = _shipped_runs(
                    rotor, spec, crack_cls, speed, n_rev,
                    (256,) if quick else SHIPPED_STEPS_PER_REV, vals)
            results.append(row)
    return results


def _line(label, y, z):
    if "2x_m" not in y:  # the project's linear solution: 0x and 1x only
        return (f"{label:24} {y['0x_m'] * 1e6:8.3f} {y['1x_m'] * 1e6:8.3f} "
                f"({y['1x_phase_deg']:6.1f}) {'':34}{z['1x_m'] * 1e6:8.3f} "
                f"({z['1x_phase_deg']:6.1f})")
    return (f"{label:24} {y['0x_m'] * 1e6:8.3f} {y['1x_m'] * 1e6:8.3f} "
            f"({y['1x_phase_deg']:6.1f}) {y['2x_m'] * 1e6:8.4f} ({y['2x_phase_deg']:6.1f}) "
            f"{y['3x_m'] * 1e6:8.4f} {z['1x_m'] * 1e6:8.3f} ({z['1x_phase_deg']:6.1f}) "
            f"{z['2x_m'] * 1e6:8.4f} ({z['2x_phase_deg']:6.1f})")


def print_table(results, wall):
    print()
    print(f"node 23, um (phase deg) {'y 0x':>8} {'y 1x':>17} {'y 2x':>17} {'y 3x':>8} "
          f"{'z 1x':>17} {'z 2x':>17}")
    for r in results:
        tag = f"{r['speed_rpm']:4.0f} {'cracked' if r['cracked'] else 'uncracked'}"
        print(_line(tag, r["y"], r["z"]))
        if "project_linear" in r:
            print(_line("     project linear", r["project_linear"]["y"],
                        r["project_linear"]["z"]))
        for k, v in r.get("run_crack_as_shipped", {}).items():
            lab = f"     run_crack {k}" if k != "extrapolated" else "     run_crack dt->0"
            print(_line(lab, v["y"], v["z"]))
    by = {(r["speed_rpm"], r["cracked"]): r for r in results}
    c840, u840 = by[(840.0, True)]["y"]["2x_m"], by[(840.0, False)]["y"]["2x_m"]
    c1344 = by[(1344.0, True)]["y"]["2x_m"]
    s840 = by[(840.0, True)]["run_crack_as_shipped"]["256"]["y"]["2x_m"]
    worst = max(r["window_agreement"] for r in results)
    print(f"RESULT ross_crack y2x_um_840={c840 * 1e6:.4f} y2x_um_840_uncracked={u840 * 1e6:.2e} "
          f"y2x_um_1344={c1344 * 1e6:.4f} y2x_um_840_run_crack_256={s840 * 1e6:.4f} "
          f"window_agreement={worst:.1e} wall_s={wall:.0f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--quick", action="store_true", help="0.5 s runs, nothing written")
    ap.add_argument("--steps-per-rev", type=int, default=STEPS_PER_REV)
    args = ap.parse_args(argv)

    import ross as rs

    from ensemble.model.rotor_file import load_rotor

    t_start = time.perf_counter()
    spec = load_rotor(None)
    if spec.rub is None or spec.rub.node != PROJECT_ELEMENT + 1:
        raise SystemExit(f"this script expects the rub at node {PROJECT_ELEMENT + 1}")
    rotor, model = project_damped_rotor(spec)
    crack_cls = patched_crack_class()
    damping, sigma = check_damping(rotor, model)
    crack = crack_constants(rotor, crack_cls)
    t_need = 0.5 if args.quick else DECAY_FACTOR / sigma
    spr = args.steps_per_rev
    results = time_responses(rotor, spec, model, crack_cls, t_need, spr, args.quick)
    total = time.perf_counter() - t_start
    print_table(results, total)
    if args.quick:
        return 0

    data = {
        "made_by": f"python benchmarks/ross_crack_reference.py (ROSS {rs.__version__})",
        "ross_version": rs.__version__,
        "rotor": "default",
        "rotor_file": "ensemble/data/default_rotor.toml",
        "rotor_sha256": hashlib.sha256(ROTOR_FILE.read_text().encode()).hexdigest(),
        "frames": ("project y = ROSS y (weight along -y); project z = -(ROSS x); project x "
                   "(axial) = ROSS z; ROSS node = project node - 1; the shaft turns from +y "
                   "to +z (project), shaft angle Omega t, 0 at t = 0; unbalance at project "
                   "phase 0 = ROSS phase 90 deg"),
        "crack": crack,
        "damping": {
            "form": ("C = alpha M + beta K + C_bearing + C_base (the project's, beta on the "
                     "structure), given to ROSS as one matrix (a ross.Rotor subclass "
                     "overriding C()), M and K of the whole ROSS model"),
            "alpha_per_s": model.alpha, "beta_s": model.beta,
            "xi": [spec.damping.xi_1, spec.damping.xi_2],
            "at_rpm": [spec.damping.omega_n1_rpm, spec.damping.omega_n2_rpm],
            "bearing_c_y_c_z_N_s_per_m": [[b.c_y, b.c_z] for b in spec.bearings],
            "pedestal_c_base_N_s_per_m": [p.c_base for p in spec.pedestals],
            **damping,
        },
        "integration": integration_record(results, spr, sigma, t_need),
        "gravity_m_per_s2": 9.8065,
        "results": results,
        "run_wall_s": round(total, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


def integration_record(results, spr, sigma, t_need):
    def per_speed(key):
        return {str(int(s)): next(r[key] for r in results if r["speed_rpm"] == s)
                for s in SPEEDS_RPM}

    return {
        "method": ("reference values (results[].y, .z): ross.utils.newmark (gamma 0.5, "
                   "beta 0.25, tol 1e-6), direct (no model reduction), from rest, gravity "
                   "(9.8065 m/s^2 along -y, ROSS's gravitational_force) and the unbalance "
                   "from t = 0, ROSS's M, C (above) + Omega G, K, loads and crack matrices, "
                   "the cracked element in the stiffness of each new step (scheme "
                   "'implicit', second order in dt). results[].run_crack_as_shipped: ROSS's "
                   "Crack.run (= Rotor.run_crack), the crack force from the previous step's "
                   "displacement on the load side, first order in dt; 'extrapolated' = "
                   "2 X(fine) - X(coarse) of the complex harmonics"),
        "steps_per_rev": spr, "run_crack_steps_per_rev": list(SHIPPED_STEPS_PER_REV),
        "window_revs": WINDOW_REVS,
        "revolutions": per_speed("revolutions"), "t_end_s": per_speed("t_end_s"),
        "dt_s": per_speed("dt_s"),
        "decay_sigma_per_s": sigma, "t_min_s": t_need,
        "model_reduction": None,
        "harmonics": ("DFT over the last window_revs revolutions, x = A cos(k Omega t + "
                      "phase), t from the start; 0x = mean; window_agreement = max relative "
                      "change of the complex 1x, 2x (and y 0x) from the window before (a "
                      "harmonic below 1e-3 of the 1x relative to the 1x)"),
        "step_change": ("results[].step_change_from_half_steps: the implicit run at half "
                        "the steps; relative change of the amplitudes, change of the phases "
                        "(deg); second order, so the reference's own step error is about a "
                        "third of it"),
    }


if __name__ == "__main__":
    sys.exit(main())
