"""The variant parameters a fault declares (column, SI unit and allowed range), and the
error of a variant row that cannot be run.

The variant table (``ensemble.engine.variants``) checks every declared column against its
range before any kernel runs; its error names the row, the column, the value and the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    """A number column of the variant table, allowed in [low, high] ((low, high] with
    ``low_open``; and inf itself with ``infinite``, for a value that may be absent)."""

    name: str
    low: float
    high: float = math.inf
    unit: str = ""  # SI, as the errors print it ("m", "N/m", "N s/m"; "" dimensionless)
    low_open: bool = False
    infinite: bool = False
    meaning: str = ""

    @property
    def range(self) -> tuple[float, bool, float, str]:
        """(low, low_open, high, unit) as ``ensemble.engine.variants.RANGES`` holds them."""
        return self.low, self.low_open, self.high, f" {self.unit}" if self.unit else ""


class VariantError(ValueError):
    """A variant row that cannot be run; the message names the row and the column."""


def row_name(df, row: int) -> str:
    """How an error names row ``row`` of a variant table: its position and variant_id."""
    vid = df["variant_id"].iloc[row] if "variant_id" in df else row
    return f"variants row {row} (variant_id {vid})"
