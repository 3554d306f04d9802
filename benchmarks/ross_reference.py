"""Reference critical speeds of a rotor file from ROSS, an independent rotordynamics code.

    python benchmarks/ross_reference.py [ROTOR]        (a rotor file or a built-in name)

ROSS (``pip install ross-rotordynamics``, kept out of the project's dependencies) builds the
same rotor from the file: Timoshenko shaft elements (Cowper's shear coefficient, rotary
inertia, gyroscopic terms), rigid discs, the bearings without cross terms, and a pedestal
as a point mass linked to its bearing's node (rigid to ground in z, where the rotor file's
bearing goes to ground, and on its base spring in y). It prints the first two forward
synchronous critical speeds (``Rotor.run_critical_speed``, undamped) and the first
natural frequencies at standstill, in r/min, beside this project's
(``ensemble.model.modal``), and a RESULT line. Axes: the project's y (vertical) is ROSS's y,
its z is ROSS's -x and its x (the shaft's axis) ROSS's z, so both frames are right-handed and
both shafts turn the same way (``benchmarks/ross_crack_reference.py`` checks it on phases).
"""

from __future__ import annotations

import sys

import numpy as np


def ross_rotor(spec):
    import ross as rs

    mat = rs.Material(name="rotor_steel", rho=spec.material.rho, E=spec.material.E,
                      Poisson=spec.material.nu)
    sh = spec.shaft
    shaft = [rs.ShaftElement(L=L, idl=di, odl=do, material=mat, n=i,
                             shear_effects=sh.shear_effects, rotary_inertia=sh.rotary_inertia,
                             gyroscopic=sh.gyroscopic, shear_method_calc="cowper")
             for i, (L, do, di) in enumerate(zip(sh.element_lengths, sh.outer_diameters,
                                                 sh.inner_diameters, strict=True))]
    discs = [rs.DiskElement(n=d.node - 1, m=d.mass, Id=d.I_d, Ip=d.I_p) for d in spec.discs]
    n_nodes = sh.n_nodes
    bearings, masses = [], []
    peds = {p.name: k for k, p in enumerate(spec.pedestals)}
    for b in spec.bearings:
        if b.pedestal is None:
            bearings.append(rs.BearingElement(n=b.node - 1, kxx=b.k_z, kyy=b.k_y, cxx=0, cyy=0))
            continue
        p = spec.pedestals[peds[b.pedestal]]
        link = n_nodes + peds[b.pedestal]
        bearings.append(rs.BearingElement(n=b.node - 1, n_link=link, kxx=b.k_z, kyy=b.k_y,
                                          cxx=0, cyy=0))
        bearings.append(rs.BearingElement(n=link, kxx=1e15, kyy=p.k_base, cxx=0, cyy=0))
        masses.append(rs.PointMass(n=link, m=p.mass))
    return rs.Rotor(shaft, discs, bearings, point_mass_elements=masses)


def main(argv=None) -> int:
    from ensemble.model.assembly import RotorModel
    from ensemble.model.modal import critical_speeds, modes
    from ensemble.model.rotor_file import load_rotor

    argv = sys.argv[1:] if argv is None else argv
    spec = load_rotor(argv[0] if argv else None)
    try:
        rotor = ross_rotor(spec)
    except ImportError:
        print("ROSS is not installed: pip install ross-rotordynamics (in another venv)")
        return 2
    rpm = 60 / (2 * np.pi)
    crit = rotor.run_critical_speed(num_modes=12)
    whirl = np.asarray(crit.whirl_direction)
    ross_fwd = sorted(w * rpm for w, wh in zip(crit.wn(), whirl, strict=True)
                      if str(wh).lower().startswith("f"))[:2]
    ross_still = sorted(rotor.run_modal(speed=0).wn * rpm)[:4]
    model = RotorModel(spec)
    ours = [c.rpm for c in critical_speeds(model.matrices(), 20000) if c.whirl == "forward"][:2]
    still = list(modes(model.matrices(), 0.0, damped=False).freq_hz[:4] * 60)
    print(f"rotor: {spec.source}")
    print(f"forward critical speeds (r/min): ROSS {ross_fwd[0]:.1f}, {ross_fwd[1]:.1f}; "
          f"this code {ours[0]:.1f}, {ours[1]:.1f}")
    print("standstill natural frequencies (r/min): ROSS "
          + ", ".join(f"{w:.1f}" for w in ross_still) + "; this code "
          + ", ".join(f"{w:.1f}" for w in still))
    print(f"RESULT ross_critical_rpm={ross_fwd[0]:.1f},{ross_fwd[1]:.1f} "
          f"ross_standstill_rpm={ross_still[0]:.1f},{ross_still[2]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
