"""Rotor-file values by key: read, set and write back one value of a rotor file.

A key names a value the way the file spells it:

- ``shaft.outer_diameter``, ``damping.beta_on``, ``rub.eps_T``, ``pedestal.right.mass``;
- an entry of an array of tables by position or by name: ``disc[0].unbalance``,
  ``disc[disc 2].width``, ``bearing[1].k_y``;
- part of a per-element list: ``shaft.element_length[0:9]`` sets elements 1 to 9 (Python's
  slice, 0-based, end excluded) to one value; a single number in the file is first spread
  to every element, so the others keep theirs.

``with_values`` gives the rotor with some values changed, checked as a file is
(``ensemble.model.rotor_file.parse_rotor``: an error names the key and the range), and
``dumps`` writes the rotor's table back as TOML, so that a changed rotor is a rotor file.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib

from .rotor_file import RotorFileError, RotorSpec, parse_rotor

PER_ELEMENT = ("element_length", "outer_diameter", "inner_diameter")
_PART = re.compile(r"^(?P<name>[A-Za-z_]\w*)(?:\[(?P<index>[^\]]+)\])?$")
# The node numbers give every channel its name (ensemble.model.channels) and the engine its
# retained DOFs: a rotor changed by key keeps them.
NODE_KEYS = ("node", "n_elements", "pedestal", "direction")


def key_parts(key: str) -> list[tuple[str, str | None]]:
    """'disc[disc 2].width' -> [('disc', 'disc 2'), ('width', None)]."""
    out = []
    for part in _split(key):
        m = _PART.match(part)
        if not m:
            raise RotorFileError(f"rotor key {key!r}: {part!r} is not a name or name[index]")
        out.append((m["name"], m["index"]))
    if not out:
        raise RotorFileError(f"rotor key {key!r}: empty")
    return out


def _split(key: str) -> list[str]:
    """The key's dotted parts; a dot inside [...] belongs to its index."""
    parts, depth, cur = [], 0, ""
    for ch in key:
        depth += (ch == "[") - (ch == "]")
        if ch == "." and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    return [*parts, cur]


def _entry(items: list, index: str, key: str) -> dict:
    """items[index]: a position, or the entry whose name is index."""
    if re.fullmatch(r"-?\d+", index.strip()):
        i = int(index)
        if not -len(items) <= i < len(items):
            raise RotorFileError(f"rotor key {key!r}: index {i} out of range; the file has "
                                 f"{len(items)} entries")
        return items[i]
    named = [it for it in items if isinstance(it, dict) and it.get("name") == index.strip()]
    if not named:
        names = ", ".join(repr(it.get("name")) for it in items if isinstance(it, dict))
        raise RotorFileError(f"rotor key {key!r}: no entry named {index.strip()!r}; "
                             f"allowed {names or 'none'}")
    return named[0]


def element_slice(index: str, n: int, key: str) -> slice:
    m = re.fullmatch(r"\s*(-?\d*)\s*:\s*(-?\d*)\s*", index)
    if not m:
        raise RotorFileError(f"rotor key {key!r}: [{index}] is not a slice start:stop")
    s = slice(int(m[1]) if m[1] else None, int(m[2]) if m[2] else None)
    if not range(n)[s]:
        raise RotorFileError(f"rotor key {key!r}: [{index}] selects no element of {n}")
    return s


def _locate(data: dict, key: str) -> tuple[dict, str, str | None]:
    """The table that holds the key's value, the value's name and its slice (or None)."""
    parts = key_parts(key)
    table: object = data
    for name, index in parts[:-1]:
        if not isinstance(table, dict) or name not in table:
            raise RotorFileError(f"rotor key {key!r}: no table {name!r} in the rotor file")
        table = table[name]
        if index is not None:
            if not isinstance(table, list):
                raise RotorFileError(f"rotor key {key!r}: {name!r} is not an array of tables")
            table = _entry(table, index, key)
        elif isinstance(table, list):
            raise RotorFileError(f"rotor key {key!r}: {name!r} is an array of tables; give "
                                 f"{name}[position] or {name}[name]")
    name, index = parts[-1]
    if not isinstance(table, dict):
        raise RotorFileError(f"rotor key {key!r}: not a table")
    if name in NODE_KEYS:
        raise RotorFileError(f"rotor key {key!r}: node numbers and roles are not changed by "
                             f"key (every channel is named after them)")
    if index is not None and name not in PER_ELEMENT:
        raise RotorFileError(f"rotor key {key!r}: only {', '.join(PER_ELEMENT)} take a slice")
    return table, name, index


def get_value(data: dict, key: str):
    """The value at ``key`` (a slice gives the list of its elements)."""
    table, name, index = _locate(data, key)
    if name not in table:
        raise RotorFileError(f"rotor key {key!r}: {name!r} is not given in the rotor file")
    value = table[name]
    if index is None:
        return value
    n = data["shaft"]["n_elements"]
    values = value if isinstance(value, list) else [value] * n
    return values[element_slice(index, n, key)]


def set_value(data: dict, key: str, value) -> None:
    """Set ``key`` to ``value`` in the rotor table ``data`` (in place)."""
    table, name, index = _locate(data, key)
    if isinstance(value, float) and not math.isfinite(value):
        raise RotorFileError(f"rotor key {key!r}: {value!r} is not a finite number")
    if index is None:
        table[name] = value
        return
    n = data["shaft"]["n_elements"]
    old = table.get(name, 0.0)
    values = list(old) if isinstance(old, list) else [old] * n
    for i in range(n)[element_slice(index, n, key)]:
        values[i] = value
    table[name] = values


def rotor_table(spec: RotorSpec) -> dict:
    """The rotor's table as read from its file (a rotor built in Python has none)."""
    if not spec.text:
        raise RotorFileError(f"{spec.source}: rotor values by key need a rotor read from a "
                             f"rotor file (this one has no file text)")
    return tomllib.loads(spec.text)


def with_values(base: dict, values: dict, source: str = "rotor with values by key"
                ) -> RotorSpec:
    """The rotor of table ``base`` with ``values`` ({key: value}) set, checked as a file;
    its ``text`` is the TOML of the changed table (``dumps``)."""
    data = copy.deepcopy(base)
    for key, value in values.items():
        set_value(data, key, value.item() if hasattr(value, "item") else value)
    text = dumps(data)
    try:
        return parse_rotor(data, source, text)
    except RotorFileError as exc:
        changed = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        raise RotorFileError(f"{exc} (with {changed})") from None


# ---------------------------------------------------------------------------------------
# TOML writer for the rotor file's subset: tables, arrays of tables, numbers, strings,
# booleans and lists of those.

def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to a rotor file")


def _is_table(v) -> bool:
    return isinstance(v, dict)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _write(table: dict, path: list[str], lines: list[str]) -> None:
    plain = {k: v for k, v in table.items() if not _is_table(v) and not _is_table_array(v)}
    if plain or not path:
        if path:
            lines.append(f"[{'.'.join(path)}]")
        lines += [f"{k} = {_scalar(v)}" for k, v in plain.items()]
        lines.append("")
    for k, v in table.items():
        if _is_table(v):
            _write(v, [*path, k], lines)
        elif _is_table_array(v):
            for item in v:
                lines.append(f"[[{'.'.join([*path, k])}]]")
                lines += [f"{kk} = {_scalar(vv)}" for kk, vv in item.items()]
                lines.append("")


def dumps(data: dict, header: str = "") -> str:
    """TOML text of a rotor table; ``header`` lines go first as comments."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    _write(data, [], lines)
    return "\n".join(lines).rstrip() + "\n"
