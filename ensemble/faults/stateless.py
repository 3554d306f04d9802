"""The declarations of a fault without state of its own: no switches, history, counts,
extras or recorded channels, no slower decay than the rotor's, no result columns. A fault
module takes them all (``from ensemble.faults.stateless import *``) and defines after that
line the ones it has of its own, instead of writing the empty ones out (``ensemble.faults``,
the contract)."""

import taichi as ti

__all__ = ["EXTRA", "EXTRA_START", "HIST", "IPAR", "RECORD", "STATS", "TWIN_SCALED",
           "accumulate_np", "accumulate_ti", "carry_np", "carry_ti", "results",
           "slowest_decay", "start_history"]

IPAR = ()
HIST = ()
STATS = ()
EXTRA = ()
EXTRA_START = ()
RECORD = ()
TWIN_SCALED = ()


def start_history(hist, u, lay) -> None:
    """No history to start."""


def slowest_decay(table, lin, lay):
    """None: no state slower than the rotor's modes."""
    return None


@ti.func
def accumulate_ti(extra, stats: ti.template(), hist: ti.template(), lay: ti.template()):
    """No window counts."""
    pass


@ti.func
def carry_ti(extra, lam: ti.f64, hist: ti.template(), lay: ti.template()):
    """No history to carry."""
    pass


# Many arguments on purpose: the counts' arrays and the rows they go to.
def accumulate_np(stats, hist, k, ka, ex, a, lay) -> None:  # noqa: PLR0913
    """No window counts."""


def carry_np(hist, k, ex, lay) -> None:
    """No history to carry."""


def results(stats, batch, table, length, lay) -> dict:
    """No result columns."""
    return {}
