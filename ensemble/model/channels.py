"""Names of the output channels, taken from the rotor, never from the default one.

The engine reports five DOFs: y and z at the rub node, y and z at the node whose bearing
sits on the loosened pedestal, and the pedestal's y_p. Their names carry the rotor file's
node numbers: ``y23``, ``z23``, ``y26``, ``z26``, ``y_p`` for the default rotor, ``y14``
... for a rotor with its rub at node 14. Every table column, history channel, figure label
and file name is built from a :class:`Channels`, and the tables carry the roles in the
columns ``rub_node`` and ``pedestal_bearing_node`` (and the metadata), so that a script can
find them without knowing the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd


@dataclass(frozen=True)
class Channels:
    rub_node: int
    bearing_node: int  # the node whose bearing sits on the loosened pedestal

    @classmethod
    def of_spec(cls, spec) -> Channels:
        """From a ``RotorSpec``: its rub node and its (one) pedestal bearing's node."""
        bearing = next(b.node for b in spec.bearings if b.pedestal)
        return cls(int(spec.rub.node), int(bearing))

    @classmethod
    def of_meta(cls, meta: dict) -> Channels:
        return cls(int(meta["rub_node"]), int(meta["pedestal_bearing_node"]))

    @classmethod
    def of_table(cls, variants: pd.DataFrame) -> Channels:
        """From a variant table's role columns."""
        first = variants.iloc[0]
        return cls(int(first["rub_node"]), int(first["pedestal_bearing_node"]))

    @property
    def rub_y(self) -> str:
        return f"y{self.rub_node}"

    @property
    def rub_z(self) -> str:
        return f"z{self.rub_node}"

    @property
    def bearing_y(self) -> str:
        return f"y{self.bearing_node}"

    @property
    def bearing_z(self) -> str:
        return f"z{self.bearing_node}"

    @property
    def dofs(self) -> tuple[str, ...]:
        """The five output DOFs, in the engine's order (``ensemble.kernels.layout.Q_OUT``)."""
        return (self.rub_y, self.rub_z, self.bearing_y, self.bearing_z, "y_p")

    @property
    def poincare(self) -> tuple[str, ...]:
        """Poincare channels: the five displacements (m), then their velocities (m/s)."""
        return self.dofs + tuple(f"v_{d}" for d in self.dofs)

    @property
    def history(self) -> tuple[str, ...]:
        """History channels (``ensemble.kernels.layout.REC``): the output DOFs, then what the faults
        record (``RECORD``: F_N, F_T, state of the rub)."""
        from ensemble.kernels.layout import RECORD

        return self.dofs + tuple(channel for _, channel in RECORD)

    @property
    def pp_columns(self) -> list[str]:
        return [f"pp_{d}_m" for d in self.dofs]

    def roles(self) -> dict[str, int]:
        return {"rub_node": self.rub_node, "pedestal_bearing_node": self.bearing_node}
