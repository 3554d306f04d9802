"""The interactive atlas (``atlas.html``) of a run, tested in headless Chromium.

A small three-axis run of the real engine (coupled fault, gamma x kappa x delta_1, the
gamma = 5.5 variants recorded): hovering a cell shows that variant's row of
``variants.parquet``; clicking it fills the panel with that variant's history table values;
the facet selector switches delta_1; the page asks for nothing but its own files. A variant
without a history is re-run by ``rotor-ensemble inspect`` with the run's bits. A synthetic
100 000-cell run shows that a large atlas opens and answers a hover.

Screenshots go to ``$ATLAS_SCREENSHOTS`` when set (else the test's temporary folder).
"""

import os
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from browser import browser_page, screen_xy, source_data, wait_ready

from ensemble.cli import main
from ensemble.explorer import details
from ensemble.study.export import read_parquet

SWEEP = """
name = "atlas3"
title = "Atlas test: gamma x kappa x delta_1"
cases = ["coupled"]
record = { gamma = [3.0] }
[fixed]
gap = 60e-6
[axes]
gamma = [2.0, 3.0]
kappa = [4.0, 6.0]
delta_1 = [0.1e-3, inf]
[settings]
transient_revs = 100
record_revs = 80
verify = true
[report]
regime = { x = "gamma", y = "kappa", facet = "delta_1" }
swept = "gamma"
"""
# The largest time from opening the 100 000-cell page to its first hover answer: a loose
# bound that leaves room for a slow host; the time itself is benchmarks/atlas_page.py's.
LARGE_OPEN_AND_HOVER_S = 30.0


def _shots(tmp_path) -> Path:
    folder = Path(os.environ.get("ATLAS_SCREENSHOTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="module")
def atlas_run(tmp_path_factory, taichi_cpu):
    root = tmp_path_factory.mktemp("atlas")
    sweep = root / "atlas3.toml"
    sweep.write_text(SWEEP)
    out = root / "run"
    assert main(["run", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


def _tip(page) -> dict:
    """The visible tooltip's fields: {label: text}."""
    tip = page.locator(".atlas-tip").first
    tip.wait_for()
    fields = {"variant": tip.locator(".atlas-variant_id").inner_text()}
    for row in tip.locator("tr").all():
        fields[row.locator("th").inner_text().strip()] = row.locator("td").inner_text().strip()
    return fields


def _select_facet(page, index: int) -> None:
    """Pick facet ``index`` in the selector, and wait until the map shows it."""
    select = page.locator("select")
    select.select_option(index=index)
    label = select.locator("option").nth(index).inner_text()
    page.wait_for_function("([name, label]) => Bokeh.documents[0].get_model_by_name(name)"
                           ".title.text.endsWith(label)", arg=["atlas_map_coupled", label])


def _click_until_shown(page, x: float, y: float, tries: int = 3) -> None:
    """Click a map cell until the detail panel shows a variant: on a loaded machine a click
    that lands while the map redraws after a facet change can be lost (seen once in CI)."""
    for _ in range(tries - 1):
        page.mouse.click(x, y)
        try:
            page.wait_for_function("() => window.rotorAtlas && rotorAtlas.shown >= 1",
                                   timeout=8000)
            return
        except Exception:  # noqa: BLE001 (playwright's TimeoutError): click again
            page.wait_for_timeout(600)
    page.mouse.click(x, y)
    page.wait_for_function("() => window.rotorAtlas && rotorAtlas.shown >= 1")


def _close(shown: str, value: float) -> bool:
    if shown == "∞":
        return np.isinf(value)
    return float(shown) == pytest.approx(float(f"{value:.6g}"), rel=1e-12)


def test_the_atlas_answers_hover_click_and_facet_from_the_run_tables(atlas_run, tmp_path):
    out = atlas_run
    assert (out / "atlas.html").exists()
    assert 'href="atlas.html"' in (out / "index.html").read_text()
    v, _ = read_parquet(out / "variants.parquet")
    h, _ = read_parquet(out / "histories.parquet")
    ch_y, ch_z = f"y{v.rub_node.iloc[0]}", f"z{v.rub_node.iloc[0]}"
    shots = _shots(tmp_path)
    with browser_page() as page:
        page.goto((out / "atlas.html").as_uri())
        wait_ready(page)
        # the cell gamma = 3 (column 1), kappa = 6 (row 1) of the first facet (delta_1 0.1 mm)
        row = v[(v.gamma == 3.0) & (v.kappa == 6.0) & (v.delta_1 == 0.1e-3)].iloc[0]
        page.mouse.move(*screen_xy(page, "atlas_map_coupled", 1, 1))
        tip = _tip(page)
        page.screenshot(path=str(shots / "atlas_hover.png"))
        assert int(tip["variant"]) == row.variant_id
        assert tip["motion"] == row.motion
        assert _close(tip["Speed ratio γ = Ω/ωn1 (-)"], row.gamma)
        assert _close(tip["Bolt stiffness exponent κ (kb1 = 2·10^κ N/m)"], row.kappa)
        assert _close(tip["Bolt clearance δ1 (mm)"], row.delta_1 * 1e3)
        assert _close(tip["Rub clearance g0 (µm)"], row.gap * 1e6)
        assert tip["label robust"] == {True: "yes", False: "no"}[bool(row.label_robust)]
        assert tip["verification"] == row.robust_note
        # click: the panel's orbit is the history table's y, z at the rub node (µm)
        page.mouse.click(*screen_xy(page, "atlas_map_coupled", 1, 1))
        page.wait_for_function("() => window.rotorAtlas && rotorAtlas.shown >= 1")
        orbit = source_data(page, "atlas_orbit")
        mine = h[h.variant_id == row.variant_id].set_index("t_s")
        assert len(orbit["t_s"]) >= 8 * 64  # the last 8 revolutions at >= 64 samples each
        at = mine.loc[orbit["t_s"]]
        assert np.array_equal(np.asarray(orbit["y"]), at[ch_y].to_numpy() * 1e6)
        assert np.array_equal(np.asarray(orbit["z"]), at[ch_z].to_numpy() * 1e6)
        assert orbit["t_s"][-1] == mine.index[-1]
        assert len(source_data(page, "atlas_points")["y"]) == 80  # the Poincare samples
        assert "recorded in the run" in page.locator(".atlas-info").inner_text()
        page.screenshot(path=str(shots / "atlas_panel.png"))
        assert source_data(page, "atlas_mark_atlas_map_coupled") == {"x": [1.0], "y": [1.0]}
        # the facet selector: delta_1 = inf; the same cell is now that facet's variant
        _select_facet(page, 1)
        assert source_data(page, "atlas_mark_atlas_map_coupled")["x"] == []  # not its cell
        page.mouse.move(10, 10)
        page.mouse.move(*screen_xy(page, "atlas_map_coupled", 1, 1))
        other = v[(v.gamma == 3.0) & (v.kappa == 6.0) & np.isinf(v.delta_1)].iloc[0]
        tip = _tip(page)
        assert int(tip["variant"]) == other.variant_id
        assert tip["Bolt clearance δ1 (mm)"] == "∞"
        assert tip["motion"] == other.motion and tip["verification"] == other.robust_note
        assert tip["label robust"] == {True: "yes", False: "no"}[bool(other.label_robust)]
        page.screenshot(path=str(shots / "atlas_facet.png"))
        # a click here, then the first facet's cell again: the panel follows each click
        page.mouse.click(*screen_xy(page, "atlas_map_coupled", 1, 1))
        page.wait_for_function(f"() => rotorAtlas.current.variant_id == {other.variant_id}")
        _select_facet(page, 0)
        page.wait_for_timeout(600)  # two clicks on one spot within this read as a double tap
        page.mouse.click(*screen_xy(page, "atlas_map_coupled", 1, 1))
        page.wait_for_function(f"() => rotorAtlas.current.variant_id == {row.variant_id}")
        assert not page.errors
        assert all(u.startswith("file://") for u in page.requests), page.requests


def test_inspect_reruns_a_variant_with_the_run_bits_and_the_panel_shows_it(atlas_run,
                                                                           capsys, tmp_path):
    out = atlas_run
    v, _ = read_parquet(out / "variants.parquet")
    row = v[(v.gamma == 2.0) & (v.kappa == 4.0) & np.isinf(v.delta_1)].iloc[0]
    vid = int(row.variant_id)
    assert not row.record
    entry = _entry(out, vid)
    assert entry["history"] is None and entry["n_poincare"] == 80
    assert main(["inspect", str(out), "--variant", str(vid)]) == 0
    printed = capsys.readouterr().out
    assert "equal the run's, bit for bit" in printed
    assert "reload atlas.html" in printed
    again, _ = read_parquet(out / "inspect" / f"v{vid}" / "variants.parquet")
    assert again.motion.iloc[0] == row.motion
    entry = _entry(out, vid)
    assert entry["history_source"] == "inspect"
    with browser_page() as page:
        page.goto((out / "atlas.html").as_uri())
        wait_ready(page)
        _select_facet(page, 1)
        _click_until_shown(page, *screen_xy(page, "atlas_map_coupled", 0, 0))
        assert page.evaluate("() => rotorAtlas.current.variant_id") == vid
        assert len(source_data(page, "atlas_orbit")["y"]) >= 8 * 64
        assert "re-run of this variant alone" in page.locator(".atlas-info").inner_text()
        page.screenshot(path=str(_shots(tmp_path) / "atlas_inspected.png"))
    assert main(["inspect", str(out), "--variant", "99"]) == 2
    assert "--variant: 99 is not a variant" in capsys.readouterr().err


def _entry(out: Path, vid: int) -> dict:
    return details.read_chunk(out, details.chunk_of(vid))[str(vid)]


def test_a_100000_cell_atlas_opens_and_answers_a_hover(tmp_path):
    from ensemble.explorer.page import write_atlas
    from ensemble.study.store import load_run
    from ensemble.testing import synthetic_run

    out = tmp_path / "large"
    v = synthetic_run(out, 400, 250, revs=8)
    write_atlas(out, load_run(out))
    with browser_page() as page:
        t0 = time.perf_counter()
        page.goto((out / "atlas.html").as_uri())
        wait_ready(page)
        page.mouse.move(*screen_xy(page, "atlas_map_coupled", 123, 77))
        tip = _tip(page)
        elapsed = time.perf_counter() - t0
        row = v[(v.gamma == np.sort(v.gamma.unique())[123])
                & (v.kappa == np.sort(v.kappa.unique())[77])].iloc[0]
        assert int(tip["variant"]) == row.variant_id and tip["motion"] == row.motion
        assert elapsed < LARGE_OPEN_AND_HOVER_S, f"{elapsed:.1f} s to open and hover"
        page.screenshot(path=str(_shots(tmp_path) / "atlas_100k.png"))
    sizes = {p.name: p.stat().st_size for p in (out / "atlas_data").iterdir()}
    assert len(sizes) == -(-len(v) // details.CHUNK)
    assert max(sizes.values()) < 64 * 1024  # a click loads one small file


def test_plain_labels_carry_no_tex():
    from ensemble.explorer.cells import plain_label

    assert plain_label("gamma") == "Speed ratio γ = Ω/ωn1 (-)"
    assert plain_label("delta_1") == "Bolt clearance δ1 (mm)"
    assert not re.search(r"[$\\{}]", plain_label("kappa"))


def test_a_bifurcation_diagram_answers_hover_and_click(tmp_path):
    from ensemble.explorer.page import write_atlas
    from ensemble.study.store import load_run
    from ensemble.testing import synthetic_run

    out = tmp_path / "speed"
    v = synthetic_run(out, 25, 1, revs=6, record_every=4)
    write_atlas(out, load_run(out))
    row = v.iloc[8]  # recorded (every 4th)
    with browser_page() as page:
        page.goto((out / "atlas.html").as_uri())
        wait_ready(page)
        points = source_data(page, "atlas_samples_coupled_y7")
        k = points["variant_id"].index(row.variant_id)
        xy = screen_xy(page, "atlas_diagram_coupled_y7", points["x"][k], points["y"][k])
        page.mouse.move(*xy)
        tip = _tip(page)
        assert int(tip["variant"]) == row.variant_id and tip["motion"] == row.motion
        page.mouse.click(*xy)
        page.wait_for_function("() => window.rotorAtlas && rotorAtlas.shown >= 1")
        assert page.evaluate("() => rotorAtlas.current.variant_id") == row.variant_id
        assert len(source_data(page, "atlas_orbit")["y"]) == 8 * 64
        assert not page.errors
        assert all(u.startswith("file://") for u in page.requests)


def test_the_notebook_entry_carries_the_details_inline(tmp_path):
    import json

    from bokeh.models import Div, LayoutDOM

    import ensemble
    from ensemble.testing import synthetic_run

    out = tmp_path / "small"
    v = synthetic_run(out, 6, 5, facets=2, revs=4, record_every=3)
    layout = ensemble.atlas(out)
    assert isinstance(layout, LayoutDOM)
    stores = [m for m in layout.references() if isinstance(m, Div) and not m.visible]
    assert len(stores) == 1  # one copy, however many maps refer to it
    entries = {vid for part in json.loads(stores[0].text).values() for vid in part}
    assert entries == {str(i) for i in v.variant_id}


def test_a_multistart_cell_hover_gives_its_attractors_and_the_map_its_first_start():
    import pandas as pd

    from ensemble.explorer.cells import hover_values, map_panels

    v = pd.DataFrame({"variant_id": range(4), "cell": [0, 0, 1, 1], "start": [0, 1, 0, 1],
                      "case": "rub", "gamma": [1.0, 1.0, 2.0, 2.0], "kappa": 4.0,
                      "motion": ["P1", "P3", "P1", "P1"], "period": [1, 3, 1, 1]})
    att = pd.DataFrame({"cell": [0, 0, 1], "attractor": [0, 1, 0],
                        "motion": ["P1", "P3", "P1"], "basin_share": [0.5, 0.5, 1.0],
                        "n_attractors": [2, 2, 1]})
    h = hover_values(v, {"axes": {"gamma": [1, 2]}}, att)
    assert h.numbers["n_attractors"].tolist() == [2, 2, 1, 1]
    basins = h.texts["basins"]
    assert basins.names[basins.codes[0]] == "P1 0.50, P3 0.50"
    (panel,) = map_panels(v.assign(kappa=[4.0, 4.0, 4.0, 4.0]), {"axes": {}}, "gamma",
                          "kappa", attractors=att)
    assert panel.cells["variant_id"].tolist() == [0, 2]  # start 0 of each cell
    assert panel.cells["multistable"].tolist() == [True, False]  # dotted on the map


def test_report_serve_serves_the_run_folder_on_loopback(tmp_path):
    import threading
    import urllib.request

    from ensemble.commands.report import serve

    (tmp_path / "atlas.html").write_text("<html>atlas</html>")
    started = threading.Event()
    box = {}

    def ready(httpd):
        box["server"] = httpd
        started.set()

    thread = threading.Thread(target=serve, args=(tmp_path, 0, ready), daemon=True)
    thread.start()
    assert started.wait(10)
    host, port = box["server"].server_address[:2]
    assert host == "127.0.0.1"
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/atlas.html", timeout=10) as r:
        assert r.read() == b"<html>atlas</html>"
    box["server"].shutdown()
    thread.join(10)
    assert not thread.is_alive()


def test_detail_files_are_whole_when_the_samples_come_in_parts(tmp_path):
    """A run too large to hold streams its Poincare table a chunk at a time: a variant may
    span two parts, and one may have no samples at all; the files are those of one part."""
    from ensemble.model.channels import Channels
    from ensemble.study.store import load_run
    from ensemble.testing import synthetic_run

    synthetic_run(tmp_path / "run", 30, 10, revs=5, record_every=7)
    t = load_run(tmp_path / "run")
    ch = Channels.of_meta(t.meta)
    p = t.poincare[t.poincare.variant_id != 70]  # no samples (diverged at once)
    parts = [p.iloc[i:i + 333] for i in range(0, len(p), 333)]  # 333: inside variants
    args = (t.variants, t.peaks, t.histories, ch)
    details.write_details(tmp_path / "one", args[0], iter([p]), *args[1:])
    n = details.write_details(tmp_path / "parts", args[0], iter(parts), *args[1:])
    one = sorted((tmp_path / "one" / "atlas_data").iterdir())
    assert n == len(one) == 5
    for a, b in zip(one, sorted((tmp_path / "parts" / "atlas_data").iterdir()), strict=True):
        assert a.read_text() == b.read_text()
    assert _entry(tmp_path / "parts", 70)["n_poincare"] == 0
    assert _entry(tmp_path / "parts", 71)["n_poincare"] == 5
    assert _entry(tmp_path / "parts", 70 // 7 * 7)["history"] is not None


def test_a_cell_without_a_label_is_drawn_not_computed():
    from ensemble.explorer.cells import map_panels

    v = pd.DataFrame({"variant_id": range(4), "case": "rub", "gamma": [1.0, 2.0, 1.0, 2.0],
                      "kappa": [4.0, 4.0, 6.0, 6.0], "motion": ["P1", None, "P2", "P1"],
                      "rub_contact": [True, False, True, True]})
    (panel,) = map_panels(v, {"axes": {}}, "gamma", "kappa")
    assert panel.cells["code"].tolist()[1] == -1
    assert {(int(r.i), int(r.j)) for r in panel.missing.itertuples()} == {(1, 0)}
    # the rub boundary runs between computed cells only, as in the static map
    assert panel.boundary == []
