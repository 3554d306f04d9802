"""The ``rotor-ensemble`` command line: one sub-command per module in ``commands``."""

from __future__ import annotations

import argparse
import sys

from . import __version__
from .analysis.design import DesignError
from .calibration.spec import CalibrationError
from .calibration.target import TargetError
from .commands import calibrate, check, export, inspect, modal, report, run, sensitivity
from .engine.variants import VariantError
from .explorer.inspect import InspectError
from .model.rotor_file import RotorFileError
from .study.plan import PlanError
from .study.store import RunDirError
from .study.sweep import SweepError

COMMANDS = {"run": run, "calibrate": calibrate, "report": report, "inspect": inspect,
            "check": check, "export": export, "modal": modal, "sensitivity": sensitivity}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rotor-ensemble",
        description="Ensemble simulation of a rubbing rotor with a loosened pedestal.")
    p.add_argument("--version", action="version", version=f"rotor-ensemble {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, mod in COMMANDS.items():
        sp = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(sp)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command].run(args)
    except (RotorFileError, SweepError, DesignError, PlanError, VariantError,
            CalibrationError, TargetError, FileNotFoundError, InspectError, RunDirError) as exc:
        print(f"rotor-ensemble: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
