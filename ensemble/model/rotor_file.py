"""Rotor files: TOML in the form of ``ensemble/data/default_rotor.toml``, loaded and checked.

Every error is a :class:`RotorFileError` naming the key (``[disc 2].node``) and the values
allowed, raised before any computation. Units are SI throughout the file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any


class RotorFileError(ValueError):
    """A rotor file that cannot describe a physical rotor; the message names the key."""


@dataclass(frozen=True)
class Material:
    E: float  # Pa
    nu: float
    rho: float  # kg/m^3


@dataclass(frozen=True)
class Shaft:
    element_lengths: tuple[float, ...]  # m, one per element
    outer_diameters: tuple[float, ...]  # m
    inner_diameters: tuple[float, ...]  # m (0 = solid)
    shear_effects: bool = True
    rotary_inertia: bool = True
    gyroscopic: bool = True

    @property
    def n_elements(self) -> int:
        return len(self.element_lengths)

    @property
    def n_nodes(self) -> int:
        return self.n_elements + 1

    def node_positions(self) -> list[float]:
        """Axial position x (m) of every node, node 1 at x = 0."""
        xs = [0.0]
        for length in self.element_lengths:
            xs.append(xs[-1] + length)
        return xs


@dataclass(frozen=True)
class Disc:
    name: str
    node: int  # 1-based
    mass: float  # kg
    I_d: float  # kg m^2, diametral
    I_p: float  # kg m^2, polar
    unbalance: float = 0.0  # kg m
    unbalance_phase_deg: float = 0.0
    outer_diameter: float | None = None
    width: float | None = None


@dataclass(frozen=True)
class Bearing:
    name: str
    node: int
    k_y: float  # N/m
    k_z: float
    c_y: float  # N s/m
    c_z: float
    pedestal: str | None = None  # in y the bearing joins the node to this pedestal mass


@dataclass(frozen=True)
class Pedestal:
    name: str
    mass: float  # kg
    k_base: float  # N/m, pedestal pressed on its base (healthy)
    c_base: float  # N s/m


@dataclass(frozen=True)
class Damping:
    xi_1: float
    xi_2: float
    omega_n1_rpm: float | None  # None: computed from the model's first forward critical
    omega_n2_rpm: float | None
    beta_on: str = "structure"  # "structure" | "shaft"


@dataclass(frozen=True)
class Rub:
    node: int
    direction: str  # "+y", "-y", "+z", "-z": where the stop is
    gap: float  # m
    eps_N: float  # N/m
    c_rub: float  # N s/m
    mu: float
    eps_T: float | None = None  # N/m, None: equal to eps_N
    radius: float | None = None  # m, contact radius for the surface-speed slip; None: shaft


@dataclass(frozen=True)
class RotorSpec:
    """A validated rotor: the geometry and properties the FE model is built from."""

    material: Material
    shaft: Shaft
    discs: tuple[Disc, ...]
    bearings: tuple[Bearing, ...]
    pedestals: tuple[Pedestal, ...]
    damping: Damping
    rub: Rub | None
    source: str = "<python>"
    text: str = field(default="", repr=False)  # the TOML text it was read from
    # The tables of the faults that declare one (``SECTION_PARSERS``), parsed by them
    sections: dict = field(default_factory=dict, compare=False, repr=False)


# A fault's own table in a rotor file ([crack], ...): its name -> its parser
# ``parse(table, n_nodes) -> value``, which raises RotorFileError naming the key. The fault
# registry (``ensemble.faults``) provides them when it is imported; ``SECTION_PARSERS()``
# asks it each time, so a fault added to the registry brings its table along.
def _no_sections() -> dict:
    return {}


SECTION_PARSERS = _no_sections


def provide_sections(provider) -> None:
    """Set where the fault tables' parsers come from (``ensemble.faults`` does)."""
    global SECTION_PARSERS
    SECTION_PARSERS = provider


# ---------------------------------------------------------------------------------------
# Checks. Each names the key and what is allowed.

_ARRAY_TABLES = ("disc", "bearing")


def _err(key: str, msg: str) -> RotorFileError:
    return RotorFileError(f"{key}: {msg}")


def _check_keys(table: dict, key: str, required: set[str], optional: set[str]) -> None:
    """Unknown and missing keys; ``key`` is the table's name ('' for the file's top level)."""

    def name(k: str) -> str:
        if key:
            return f"{key}.{k}"
        return f"[[{k}]]" if k in _ARRAY_TABLES else f"[{k}]"

    unknown = sorted(set(table) - required - optional)
    if unknown:
        allowed = ", ".join(sorted(required | optional))
        raise _err(name(unknown[0]), f"unknown key; allowed keys in {key or 'the file'}: "
                   f"{allowed}")
    missing = sorted(required - set(table))
    if missing:
        raise _err(name(missing[0]), "missing (required)")


def _number(table: dict, key: str, name: str, *, lo: float | None = None,
            lo_open: bool = True, hi: float | None = None, hi_open: bool = False,
            default: Any = ...) -> float:
    full = f"{key}.{name}"
    if name not in table:
        if default is ...:
            raise _err(full, "missing (required)")
        return default
    v = table[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(full, f"must be a finite number, got {v!r}")
    v = float(v)
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        rng = f"{left}{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}{right}"
        raise _err(full, f"{v!r} is out of range; allowed {rng}")
    return v


def _bool(table: dict, key: str, name: str, default: bool) -> bool:
    v = table.get(name, default)
    if not isinstance(v, bool):
        raise _err(f"{key}.{name}", f"must be true or false, got {v!r}")
    return v


def _node(table: dict, key: str, n_nodes: int) -> int:
    full = f"{key}.node"
    if "node" not in table:
        raise _err(full, "missing (required)")
    v = table["node"]
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= n_nodes:
        raise _err(full, f"{v!r} is out of range; allowed integers 1..{n_nodes}")
    return v


def _per_element(table: dict, key: str, name: str, n: int, *, lo_open: bool = True,
                 default: Any = ...) -> tuple[float, ...]:
    """One number for every element, or a list of n (a stepped shaft)."""
    full = f"{key}.{name}"
    v = table.get(name, default)
    if v is ...:
        raise _err(full, "missing (required)")
    if not isinstance(v, list):
        return (_number({name: v}, key, name, lo=0.0, lo_open=lo_open),) * n
    if len(v) != n:
        raise _err(full, f"has {len(v)} values; allowed: one number or a list of {n}")
    return tuple(_number({f"{name}[{i}]": x}, key, f"{name}[{i}]", lo=0.0, lo_open=lo_open)
                 for i, x in enumerate(v))


# ---------------------------------------------------------------------------------------

def parse_rotor(data: dict, source: str = "<dict>", text: str = "") -> RotorSpec:
    """Validate a rotor table (as read from TOML) and build a :class:`RotorSpec`."""
    parsers = SECTION_PARSERS()
    _check_keys(data, "", {"material", "shaft", "bearing"},
                {"disc", "pedestal", "damping", "rub", *parsers})

    mat = data["material"]
    _check_keys(mat, "[material]", {"E", "nu", "rho"}, set())
    material = Material(
        E=_number(mat, "[material]", "E", lo=0.0),
        nu=_number(mat, "[material]", "nu", lo=-1.0, hi=0.5, hi_open=True),
        rho=_number(mat, "[material]", "rho", lo=0.0),
    )

    sh = data["shaft"]
    _check_keys(sh, "[shaft]", {"n_elements", "element_length", "outer_diameter"},
                {"inner_diameter", "shear_effects", "rotary_inertia", "gyroscopic"})
    n_el = sh["n_elements"]
    if isinstance(n_el, bool) or not isinstance(n_el, int) or not 1 <= n_el <= 2000:
        raise _err("[shaft].n_elements", f"{n_el!r} is out of range; allowed integers 1..2000")
    lengths = _per_element(sh, "[shaft]", "element_length", n_el)
    outer = _per_element(sh, "[shaft]", "outer_diameter", n_el)
    inner = _per_element(sh, "[shaft]", "inner_diameter", n_el, lo_open=False,
                         default=0.0)
    for i, (di, do) in enumerate(zip(inner, outer, strict=True)):
        if di >= do:
            raise _err("[shaft].inner_diameter",
                       f"element {i + 1}: {di!r} must be smaller than outer_diameter {do!r}")
    shaft = Shaft(lengths, outer, inner,
                  _bool(sh, "[shaft]", "shear_effects", True),
                  _bool(sh, "[shaft]", "rotary_inertia", True),
                  _bool(sh, "[shaft]", "gyroscopic", True))
    n_nodes = shaft.n_nodes

    pedestals = _parse_pedestals(data.get("pedestal", {}))
    discs = _parse_discs(data.get("disc", []), material, shaft)
    bearings = _parse_bearings(data["bearing"], n_nodes, {p.name for p in pedestals})
    damping = _parse_damping(data.get("damping", {}))
    rub = _parse_rub(data["rub"], n_nodes) if "rub" in data else None
    sections = {name: parse(data[name], n_nodes) for name, parse in parsers.items()
                if name in data}
    return RotorSpec(material, shaft, discs, bearings, pedestals, damping, rub, source, text,
                     sections)


def _parse_pedestals(tab: Any) -> tuple[Pedestal, ...]:
    if not isinstance(tab, dict):
        raise _err("[pedestal]", "must be a table of named pedestals, e.g. [pedestal.right]")
    out = []
    for name, p in tab.items():
        key = f"[pedestal.{name}]"
        if not isinstance(p, dict):
            raise _err(key, "must be a table with mass, k_base, c_base")
        _check_keys(p, key, {"mass", "k_base", "c_base"}, set())
        out.append(Pedestal(name, _number(p, key, "mass", lo=0.0),
                            _number(p, key, "k_base", lo=0.0),
                            _number(p, key, "c_base", lo=0.0, lo_open=False)))
    return tuple(out)


def _parse_discs(items: Any, material: Material, shaft: Shaft) -> tuple[Disc, ...]:
    from .elements import disc_properties

    if not isinstance(items, list):
        raise _err("[[disc]]", "must be an array of tables ([[disc]] blocks)")
    discs: list[Disc] = []
    used: dict[int, str] = {}
    for i, d in enumerate(items):
        name = d.get("name", f"disc {i + 1}")
        key = f"[[disc]] '{name}'" if "name" in d else f"[[disc]] #{i + 1}"
        geometric = {"outer_diameter", "inner_diameter", "width"}
        explicit = {"mass", "I_d", "I_p"}
        _check_keys(d, key, {"node"}, {"name", "unbalance", "unbalance_phase_deg"}
                    | geometric | explicit)
        node = _node(d, key, shaft.n_nodes)
        if node in used:
            raise _err(f"{key}.node", f"node {node} already carries {used[node]!r}; "
                       "allowed: one disc per node (merge them into one disc)")
        used[node] = name
        if geometric & set(d) and explicit & set(d):
            raise _err(key, "give either outer_diameter/inner_diameter/width or "
                       "mass/I_d/I_p, not both")
        if explicit & set(d):
            mass = _number(d, key, "mass", lo=0.0)
            I_d = _number(d, key, "I_d", lo=0.0, lo_open=False)
            I_p = _number(d, key, "I_p", lo=0.0, lo_open=False)
            do = width = None
        else:
            do = _number(d, key, "outer_diameter", lo=0.0)
            di = _number(d, key, "inner_diameter", lo=0.0, lo_open=False, default=0.0)
            if di >= do:
                raise _err(f"{key}.inner_diameter",
                           f"{di!r} must be smaller than outer_diameter {do!r}")
            # A rigid disc is thin: wider than its diameter it is a cylinder, and wider
            # than the shaft on both sides of its node it overlaps the neighbouring nodes.
            lengths = shaft.element_lengths
            span = (lengths[node - 2] if node >= 2 else 0.0) + (
                lengths[node - 1] if node <= len(lengths) else 0.0)
            w_max = min(do, span)
            width = _number(d, key, "width", lo=0.0, hi=w_max)
            mass, I_d, I_p = disc_properties(material.rho, do, di, width)
        discs.append(Disc(name, node, mass, I_d, I_p,
                          _number(d, key, "unbalance", lo=0.0, lo_open=False, default=0.0),
                          _number(d, key, "unbalance_phase_deg", lo=-360.0, lo_open=False,
                                  hi=360.0, default=0.0), do, width))
    return tuple(discs)


def _parse_bearings(items: Any, n_nodes: int, pedestal_names: set[str]) -> tuple[Bearing, ...]:
    if not isinstance(items, list) or not items:
        raise _err("[[bearing]]", "at least one [[bearing]] block is required")
    out = []
    seen: set[str] = set()
    for i, b in enumerate(items):
        key = f"[[bearing]] '{b['name']}'" if "name" in b else f"[[bearing]] #{i + 1}"
        _check_keys(b, key, {"node", "k_y", "k_z", "c_y", "c_z"}, {"name", "pedestal"})
        ped = b.get("pedestal")
        if ped is not None:
            if ped not in pedestal_names:
                allowed = ", ".join(sorted(pedestal_names)) or "none defined"
                raise _err(f"{key}.pedestal", f"{ped!r} is not a [pedestal.*] table; "
                           f"allowed: {allowed}")
            if ped in seen:
                raise _err(f"{key}.pedestal", f"pedestal {ped!r} already carries a bearing")
            seen.add(ped)
        out.append(Bearing(b.get("name", f"bearing {i + 1}"), _node(b, key, n_nodes),
                           _number(b, key, "k_y", lo=0.0), _number(b, key, "k_z", lo=0.0),
                           _number(b, key, "c_y", lo=0.0, lo_open=False),
                           _number(b, key, "c_z", lo=0.0, lo_open=False), ped))
    return tuple(out)


def _parse_damping(d: dict) -> Damping:
    key = "[damping]"
    _check_keys(d, key, set(), {"xi_1", "xi_2", "omega_n1_rpm", "omega_n2_rpm", "beta_on"})
    beta_on = d.get("beta_on", "structure")
    if beta_on not in ("structure", "shaft"):
        raise _err(f"{key}.beta_on", f"{beta_on!r}; allowed 'structure' or 'shaft'")
    w1 = _number(d, key, "omega_n1_rpm", lo=0.0, default=None)
    w2 = _number(d, key, "omega_n2_rpm", lo=0.0, default=None)
    if (w1 is None) != (w2 is None):
        raise _err(f"{key}.omega_n2_rpm" if w2 is None else f"{key}.omega_n1_rpm",
                   "give both omega_n1_rpm and omega_n2_rpm, or neither (then computed)")
    if w1 is not None and w2 <= w1:
        raise _err(f"{key}.omega_n2_rpm", f"{w2!r} must exceed omega_n1_rpm {w1!r}")
    return Damping(_number(d, key, "xi_1", lo=0.0, lo_open=False, hi=1.0, default=0.0),
                   _number(d, key, "xi_2", lo=0.0, lo_open=False, hi=1.0, default=0.0),
                   w1, w2, beta_on)


def _parse_rub(r: dict, n_nodes: int) -> Rub:
    key = "[rub]"
    _check_keys(r, key, {"node", "gap", "eps_N", "mu"},
                {"direction", "c_rub", "eps_T", "radius"})
    direction = r.get("direction", "+y")
    if direction not in ("+y", "-y", "+z", "-z"):
        raise _err(f"{key}.direction", f"{direction!r}; allowed '+y', '-y', '+z', '-z'")
    return Rub(_node(r, key, n_nodes), direction,
               _number(r, key, "gap", lo=0.0),
               _number(r, key, "eps_N", lo=0.0),
               _number(r, key, "c_rub", lo=0.0, lo_open=False, default=0.0),
               _number(r, key, "mu", lo=0.0, lo_open=False, hi=10.0),
               _number(r, key, "eps_T", lo=0.0, default=None),
               _number(r, key, "radius", lo=0.0, default=None))


def rub_radius(spec: RotorSpec) -> float:
    """Contact radius R_c (m) of the rub: [rub].radius, else the shaft's radius there."""
    if spec.rub.radius is not None:
        return spec.rub.radius
    el = min(spec.rub.node - 1, spec.shaft.n_elements - 1)
    return spec.shaft.outer_diameters[el] / 2


# Rotors shipped with the package (ensemble/data), by name: a sweep file, a calibration file
# or ``--rotor`` may name one instead of giving a path.
BUILTIN_ROTORS = {
    "default": ("default_rotor.toml", "built-in default rotor (docs/model.md section 8)"),
    "reconstruction": ("reconstruction_rotor.toml",
                       "built-in rotor 'reconstruction' (pinned by the two critical speeds "
                       "alone, docs/model.md section 8)"),
}


def load_rotor(path: str | Path | None = None) -> RotorSpec:
    """Read and validate a rotor file; ``None`` gives the built-in default rotor, and a name
    of ``BUILTIN_ROTORS`` (that is not a file here) that built-in rotor."""
    if path is None or (str(path) in BUILTIN_ROTORS and not Path(path).is_file()):
        file, source = BUILTIN_ROTORS["default" if path is None else str(path)]
        text = resources.files("ensemble.data").joinpath(file).read_text()
    else:
        p = Path(path)
        if not p.is_file():
            raise RotorFileError(f"rotor file {str(p)!r} does not exist (built-in rotors: "
                                 f"{', '.join(BUILTIN_ROTORS)})")
        text = p.read_text()
        source = str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RotorFileError(f"{source}: not valid TOML: {exc}") from None
    try:
        return parse_rotor(data, source, text)
    except RotorFileError as exc:
        raise RotorFileError(f"{source}: {exc}") from None
