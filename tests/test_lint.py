"""The code base passes its own lint (``pyproject.toml``'s ruff rules, complexity and
argument counts included), so that CI sees the shape of the code as well as its results.
ruff comes with the test extra (``pip install ".[test]"``)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_ruff_is_clean():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "."], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
