"""Small rotors for tests, examples and documentation (all SI).

``uniform_beam`` and ``jeffcott`` build :class:`RotorSpec` objects directly, without a file;
``default_rotor`` is the built-in reconstruction of the source's test rig.
"""

from __future__ import annotations

from .rotor_file import Bearing, Damping, Disc, Material, RotorSpec, Shaft, load_rotor

STEEL = Material(E=207e9, nu=0.3, rho=7850.0)
NO_DAMPING = Damping(0.0, 0.0, 1.0, 2.0, "shaft")


def default_rotor() -> RotorSpec:
    return load_rotor(None)


# Many arguments on purpose: keyword-only options of the example beam.
def uniform_beam(length: float, diameter: float, n_elements: int, *,  # noqa: PLR0913
                 material: Material = STEEL, shear: bool = True, rotary: bool = True,
                 gyroscopic: bool = True, supports: tuple[int, ...] = (1, -1),
                 k_support: float = 1e14, discs: tuple[Disc, ...] = (),
                 damping: Damping = NO_DAMPING) -> RotorSpec:
    """A uniform solid shaft on translational supports at ``supports`` (node numbers,
    -1 = last); no supports gives a free-free shaft. Stiff supports approximate pins."""
    n_nodes = n_elements + 1
    shaft = Shaft((length / n_elements,) * n_elements, (diameter,) * n_elements,
                  (0.0,) * n_elements, shear, rotary, gyroscopic)
    bearings = tuple(
        Bearing(f"support {k}", n if n > 0 else n_nodes + 1 + n, k_support, k_support, 0.0, 0.0)
        for k, n in enumerate(supports))
    return RotorSpec(material, shaft, discs, bearings, (), damping, None, "uniform_beam")


def jeffcott(length: float = 0.6, diameter: float = 0.012, disc_mass: float = 2.0,
             n_elements: int = 10, unbalance: float = 1e-4, shear: bool = False,
             k_support: float = 1e8, damping: Damping = NO_DAMPING) -> RotorSpec:
    """A Jeffcott rotor: a (nearly) massless shaft on pinned supports with a point-mass disc
    in the middle (no tilt inertia). Its critical speed is sqrt(k / m) with the mid-span
    stiffness k = 48 E I / L^3 (Euler) or 1 / (L^3 / 48 E I + L / 4 kappa_s G A) (shear)."""
    mid = n_elements // 2 + 1
    disc = Disc("disc", mid, disc_mass, 0.0, 0.0, unbalance, 0.0)
    light = Material(STEEL.E, STEEL.nu, 1e-3)  # kg/m^3: shaft mass ~1e-7 kg, negligible
    return uniform_beam(length, diameter, n_elements, material=light, shear=shear,
                        discs=(disc,), damping=damping, k_support=k_support)
