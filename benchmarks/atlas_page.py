"""The interactive atlas at size: time to write it, open it, answer a hover and a click, and
the size of its files.

    python benchmarks/atlas_page.py [--cells 100000] [--run DIR] [--repeat 3]

A synthetic run (``ensemble.testing.synthetic_run``: labels a known function of the grid,
no integration) of ``--cells`` cells (a 400 x 250 grid for 100 000, 8 Poincare samples per
variant) is written, and its ``atlas.html`` with ``ensemble.explorer.page.write_atlas``.
Headless Chromium (Debian's, driven by Playwright) then opens the page ``--repeat`` times
from ``file://``: the time until BokehJS has drawn it, until a hover's tooltip is up, and
until a click has filled the detail panel. Medians are printed.

With ``--run DIR`` (a finished run folder, such as one of ``atlas_gamma_kappa_delta``) it
writes that run's atlas and reports its file sizes as well: the page, the detail files
(count, largest, total).

The last line reads ``RESULT cells=<n> write_s=<s> open_s=<s> hover_s=<s> click_s=<s>
page_mb=<MB> data_mb=<MB> [run_variants=<n> run_page_mb=<MB> run_data_mb=<MB>
run_files=<n> run_largest_kb=<kB>]``, with the host's processor named above it.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def _host() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def sizes(out: Path) -> dict:
    from ensemble.explorer.details import DATA_DIR

    files = list((out / DATA_DIR).iterdir())
    return {"page_mb": (out / "atlas.html").stat().st_size / 1e6,
            "data_mb": sum(f.stat().st_size for f in files) / 1e6, "files": len(files),
            "largest_kb": max(f.stat().st_size for f in files) / 1e3}


def time_page(out: Path, cell: tuple[int, int], repeat: int) -> dict:
    from browser import browser_page, screen_xy, wait_ready

    times = {"open_s": [], "hover_s": [], "click_s": []}
    for _ in range(repeat):
        with browser_page() as page:
            t0 = time.perf_counter()
            page.goto((out / "atlas.html").as_uri())
            wait_ready(page)
            t1 = time.perf_counter()
            xy = screen_xy(page, "atlas_map_coupled", *cell)
            page.mouse.move(*xy)
            page.locator(".atlas-tip").first.wait_for()
            t2 = time.perf_counter()
            page.mouse.click(*xy)
            page.wait_for_function("() => window.rotorAtlas && rotorAtlas.shown >= 1")
            t3 = time.perf_counter()
        for k, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            times[k].append(dt)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, default=100_000)
    ap.add_argument("--run", type=Path, help="also write and measure this run's atlas")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from ensemble.explorer.page import write_atlas
    from ensemble.study.contents import report_tables
    from ensemble.study.store import load_run
    from ensemble.testing import synthetic_run

    nx = int(round((args.cells * 1.6) ** 0.5))
    ny = max(1, args.cells // nx)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "synthetic"
        synthetic_run(out, nx, ny, revs=8)
        t0 = time.perf_counter()
        write_atlas(out, load_run(out))
        write_s = time.perf_counter() - t0
        t = time_page(out, (nx // 3, ny // 3), args.repeat)
        s = sizes(out)
    result = (f"cells={nx * ny} write_s={write_s:.2f} open_s={t['open_s']:.2f} "
              f"hover_s={t['hover_s']:.3f} click_s={t['click_s']:.2f} "
              f"page_mb={s['page_mb']:.2f} data_mb={s['data_mb']:.1f}")
    if args.run:
        tables = report_tables(args.run)
        write_atlas(args.run, tables)
        r = sizes(args.run)
        result += (f" run_variants={len(tables.variants)} run_page_mb={r['page_mb']:.2f} "
                   f"run_data_mb={r['data_mb']:.1f} run_files={r['files']} "
                   f"run_largest_kb={r['largest_kb']:.0f}")
    print(f"host: {_host()}, {platform.python_version()}")
    print(f"RESULT {result}")


if __name__ == "__main__":
    main()
