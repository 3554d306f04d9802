"""A run killed with SIGKILL at a chosen point: the helper of the resume tests."""

import subprocess
import sys
import time
from pathlib import Path


def kill_run_when(sweep: Path, out: Path, marker: str, timeout: float = 180.0) -> int:
    """Start ``rotor-ensemble run sweep --out out`` (one process), kill it with SIGKILL as
    soon as a file matching ``marker`` appears in its chunks folder (a chunk's
    manifest), and return how many chunks it had written whole."""
    proc = subprocess.Popen([sys.executable, "-m", "ensemble.cli", "run", str(sweep), "--out",
                             str(out), "--workers", "1", "--quiet", "--no-report"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    chunks = out / "chunks"
    try:
        deadline = time.time() + timeout
        while time.time() < deadline and not (chunks.is_dir() and any(chunks.glob(marker))):
            time.sleep(0.02)
        assert any(chunks.glob(marker)), proc.communicate()[0]
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.kill()
    finally:
        proc.wait()
    return len(list(chunks.glob("*.done.json")))
