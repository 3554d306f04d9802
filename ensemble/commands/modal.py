"""``rotor-ensemble modal``: natural frequencies, critical speeds, Campbell and Bode plots."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..model.assembly import RotorModel
from ..model.craig_bampton import craig_bampton
from ..model.harmonic import bode_table
from ..model.modal import campbell, critical_speeds, modes
from ..model.rotor_file import load_rotor

HELP = "natural frequencies at standstill, critical speeds, Campbell and Bode plots"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rotor", metavar="FILE",
                   help="rotor TOML file, or a built-in rotor: default, reconstruction "
                        "(default: the built-in default rotor)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--n-modes", type=int, default=8, metavar="N",
                   help="natural frequencies to list (default 8)")
    p.add_argument("--max-rpm", type=float, default=None, metavar="RPM",
                   help="highest speed for critical speeds and plots "
                        "(default 2 x 6.5 x omega_n1)")
    p.add_argument("--campbell", metavar="PNG", help="write a Campbell diagram")
    p.add_argument("--bode", metavar="PNG", help="write a Bode plot of the unbalance response")
    p.add_argument("--node", type=int, default=None,
                   help="node of the Bode plot (default: the rub node, else the middle node)")


def _direction(shape: np.ndarray) -> str:
    """Dominant lateral direction of a mode shape: 'y', 'z' or 'yz' (whirling)."""
    ey = np.sum(np.abs(shape[0::4][: len(shape) // 4]) ** 2)
    ez = np.sum(np.abs(shape[1::4][: len(shape) // 4]) ** 2)
    return "y" if ey > 9 * ez else "z" if ez > 9 * ey else "yz"


def summary(model: RotorModel, n_modes: int = 8, max_rpm: float | None = None) -> dict:
    """Everything ``modal`` prints, as plain Python values (SI, Hz and r/min named)."""
    mats = model.matrices()
    max_rpm = max_rpm or 2 * 6.5 * model.omega_n1_rpm
    rest = modes(mats, 0.0, damped=False)
    nat = rest.freq_hz[:n_modes]
    crit = critical_speeds(mats, max_rpm=max_rpm)
    red = craig_bampton(model)
    return {
        "rotor": model.spec.source,
        "n_dof": model.n_dof,
        "natural_frequencies_hz": [float(f) for f in nat],
        "natural_frequencies_rpm": [float(f * 60) for f in nat],
        "mode_directions_at_rest": [_direction(rest.shapes[:, k]) for k in range(len(nat))],
        "critical_speeds_rpm": [{"rpm": c.rpm, "whirl": c.whirl} for c in crit],
        "omega_n1_rpm": model.omega_n1_rpm,
        "omega_n2_rpm": model.omega_n2_rpm,
        "rayleigh_alpha_per_s": model.alpha,
        "rayleigh_beta_s": model.beta,
        "beta_on": model.spec.damping.beta_on,
        "reduced_model": {
            "method": red.method, "size": red.n, "cutoff_hz": red.cutoff_hz,
            "retained": [model.dof_labels[i] for i in red.retained],
            "modes_kept_hz": [float(f) for f in red.modal_freq_hz],
        },
    }


def run(args: argparse.Namespace) -> int:
    model = RotorModel(load_rotor(args.rotor))
    s = summary(model, args.n_modes, args.max_rpm)
    max_rpm = args.max_rpm or 2 * 6.5 * model.omega_n1_rpm
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        _print_text(s)
    if args.campbell or args.bode:
        from ..figures.linear import bode_figure, campbell_figure
        from ..figures.style import save

        crit = critical_speeds(model.matrices(), max_rpm=max_rpm)
        if args.campbell:
            table = campbell(model.matrices(), np.linspace(0, max_rpm, 61), n_modes=8)
            save(campbell_figure(table, crit), args.campbell)
        if args.bode:
            node = args.node or (model.spec.rub.node if model.spec.rub else
                                 (model.n_nodes + 1) // 2)
            speeds = np.linspace(max_rpm / 400, max_rpm, 800)
            table = bode_table(model.matrices(), model.unbalance, speeds,
                               {f"y{node}": model.dof(node, "y"),
                                f"z{node}": model.dof(node, "z")})
            save(bode_figure(table, crit, title=f"Unbalance response at node {node}"),
                 args.bode)
    return 0


def _print_text(s: dict) -> None:
    print(f"rotor: {s['rotor']}  ({s['n_dof']} DOFs)")
    print("natural frequencies at standstill (undamped):")
    for f, d in zip(s["natural_frequencies_hz"], s["mode_directions_at_rest"], strict=True):
        print(f"  {f:10.3f} Hz  {f * 60:10.1f} r/min  ({d})")
    print("synchronous critical speeds (undamped, with gyroscopic terms):")
    for c in s["critical_speeds_rpm"]:
        print(f"  {c['rpm']:10.1f} r/min  {c['whirl']}")
    print(f"Rayleigh damping: alpha = {s['rayleigh_alpha_per_s']:.4g} 1/s, "
          f"beta = {s['rayleigh_beta_s']:.4g} s (on {s['beta_on']}), from "
          f"{s['omega_n1_rpm']:.1f} and {s['omega_n2_rpm']:.1f} r/min")
    r = s["reduced_model"]
    print(f"reduced model: {r['size']} DOFs ({r['method']}), retained "
          f"{', '.join(r['retained'])}, modes below {r['cutoff_hz']:.0f} Hz")
