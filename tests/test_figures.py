"""Figures drawn from one small shared engine run: files written, labels with units, legends,
cascade normalisation and frequencies, regime-map legend, HTML index."""

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba

from ensemble.figures import bifurcation, cascade, html, regime, waveforms
from ensemble.figures.style import save

SPEEDS = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]


@pytest.fixture(scope="module")
def run(taichi_cpu):
    """6 speeds x (rub, coupled), 3 healthy speeds, and a 3 x 3 gamma-kappa grid (coupled),
    all in one engine run of 32 recorded revolutions."""
    from ensemble.analysis.classify import classify_motion
    from ensemble.engine.driver import Ensemble
    from ensemble.engine.integration import IntegrationSettings

    # (a fixed transient: the figures, not the settling, are under test here)
    ens = Ensemble(settings=IntegrationSettings(record_revs=32, transient_revs=150))
    rows = [{"gamma": g, "case": c, "gap": 80e-6, "kappa": 4, "record": True, "study": "speed"}
            for c in ("rub", "coupled") for g in SPEEDS]
    rows += [{"gamma": g, "case": "healthy", "gap": 80e-6, "kappa": 4, "record": True,
              "study": "healthy"} for g in (0.5, 1.5, 2.5)]
    rows += [{"gamma": g, "case": "coupled", "gap": 50e-6, "kappa": k, "record": True,
              "study": "grid"} for k in (0, 2, 4) for g in (0.5, 1.0, 1.5)]
    res = ens.run(pd.DataFrame(rows))
    v = res.table.copy()
    motion = []
    for k in range(len(v)):
        pp = v.loc[k, ["pp_y23_m", "pp_z23_m", "pp_y26_m", "pp_z26_m", "pp_y_p_m"]]
        pp = pp.to_numpy(float)
        om = v["gamma"].iloc[k] * ens.model.omega_n1
        try:
            motion.append(classify_motion(res.poincare[k], max_period=4,
                                          channel_scale=np.concatenate([pp, pp * om / 2])
                                          ).motion)
        except ValueError:
            motion.append("transient")
    v["motion"] = motion
    v["period"] = [int(m[1:]) if m.startswith("P") else np.nan for m in motion]
    hist = pd.concat([h.assign(variant_id=k) for k, h in res.histories.items()],
                     ignore_index=True)
    return {"variants": v, "poincare": res.poincare_frame(), "histories": hist}


def _speed(run):
    v = run["variants"]
    return v[v["study"] == "speed"]


def _check_png(path, min_width=900):
    assert path.exists() and path.stat().st_size > 20_000
    img = mpimg.imread(path)
    assert img.shape[1] >= min_width  # ~6 in at 200 dpi
    assert img[..., :3].std() > 0.05  # not a blank page


def _labels(fig):
    return [ax.get_xlabel() + " | " + ax.get_ylabel() for ax in fig.axes]


def test_cascade_table_healthy_1x(run):
    v = run["variants"]
    t = cascade.cascade_table(v[v["case"] == "healthy"], run["histories"])
    assert {"gamma", "variant_id", "freq_hz", "amplitude", "amplitude_norm"} <= set(t)
    assert t["amplitude_norm"].max() == 1.0
    assert t["freq_hz"].max() <= 3.5 * 2.5 * 28.0 + 1e-9
    for g, r in t.groupby("gamma"):
        df = r["freq_hz"].diff().median()
        f_peak = r["freq_hz"].iloc[int(r["amplitude"].to_numpy().argmax())]
        assert abs(f_peak - g * 28.0) <= df  # the 1x line, gamma x 28 Hz, is the largest
        assert np.isclose(r["f_run_hz"].iloc[0], g * 28.0)


def test_cascade_figures(run, tmp_path):
    t = cascade.cascade_table(_speed(run), run["histories"], case="coupled")
    assert t["amplitude_norm"].max() == 1.0
    with pytest.raises(ValueError, match="several cases"):
        cascade.cascade_table(_speed(run), run["histories"])
    fig = cascade.cascade_heatmap(t)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "Frequency (Hz)" and "(-)" in ax.get_ylabel()
    assert "(-)" in fig.axes[1].get_ylabel()  # colour bar
    texts = {c.get_text() for c in ax.texts}
    assert {"1x", "2x", "1x/2"} <= texts
    save(fig, tmp_path / "heat.png")
    _check_png(tmp_path / "heat.png")
    save(cascade.cascade_heatmap(t, log=False), tmp_path / "heat_lin.png")
    _check_png(tmp_path / "heat_lin.png")
    fig = cascade.waterfall_figure(t)
    ax = fig.axes[0]
    assert "(Hz)" in ax.get_xlabel() and "(-)" in ax.get_zlabel()
    assert ax.get_legend() is not None
    save(fig, tmp_path / "waterfall.png")
    _check_png(tmp_path / "waterfall.png")


def test_cascade_over_kappa(run, tmp_path):
    v = run["variants"]
    grid = v[(v["study"] == "grid") & (v["gamma"] == 1.0)]
    t = cascade.cascade_table(grid, run["histories"], sweep="kappa")
    assert sorted(t["kappa"].unique()) == [0, 2, 4]
    assert t["amplitude_norm"].max() == 1.0
    fig = cascade.cascade_heatmap(t, sweep="kappa")
    assert "kappa" in fig.axes[0].get_ylabel()
    save(fig, tmp_path / "kappa.png")
    _check_png(tmp_path / "kappa.png")
    save(cascade.waterfall_figure(t, sweep="kappa"), tmp_path / "kappa3d.png")
    _check_png(tmp_path / "kappa3d.png")


@pytest.mark.parametrize("time_unit", ["rev", "s"])
def test_comparison_figure(run, tmp_path, time_unit):
    fig = waveforms.comparison_figure(_speed(run), run["histories"], 1.0, time_unit=time_unit)
    ax_y, ax_o, ax_f, ax_s = fig.axes
    assert "(µm)" in ax_y.get_ylabel() and "(µm)" in ax_o.get_xlabel()
    assert "(µm)" in ax_o.get_ylabel() and "(N)" in ax_f.get_ylabel()
    unit = "(revolutions)" if time_unit == "rev" else "(s)"
    assert all(unit in ax.get_xlabel() for ax in (ax_y, ax_f, ax_s))
    assert [t.get_text() for t in ax_s.get_yticklabels()] == ["no contact", "sliding",
                                                               "sticking"]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "single rub" in labels and "coupled" in labels
    save(fig, tmp_path / "cmp.png")
    _check_png(tmp_path / "cmp.png")


def test_pedestal_figure(run, tmp_path):
    fig = waveforms.pedestal_figure(_speed(run), run["histories"], 1.0,
                                    cases=("rub", "coupled"))
    ax_p, ax_o = fig.axes
    assert "(µm)" in ax_p.get_ylabel() and "(µm)" in ax_o.get_xlabel()
    labels = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "base" in labels and "lifted" in labels
    assert any(abs(line.get_ydata()[0]) == 0 for line in ax_p.lines)  # the base y_p = 0
    assert len(ax_p.patches) > 0  # the lifted intervals of the coupled case
    # Each loose case's lifted intervals are a band along the top, above every curve, and
    # they match y_p > 0 of its history.
    fig.canvas.draw()
    to_axes = ax_p.transAxes.inverted()
    band_bottom = min(to_axes.transform(p.get_window_extent())[0, 1] for p in ax_p.patches)
    top_of_curves = max(to_axes.transform(line.get_window_extent())[1, 1]
                        for line in ax_p.lines)
    assert top_of_curves < band_bottom + 1e-9 and band_bottom >= 1 - waveforms.BAND - 1e-9
    curve = next(line for line in ax_p.lines if line.get_label().startswith("coupled"))
    t, yp = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
    inside = np.zeros(len(t), bool)
    for patch in ax_p.patches:
        x0, x1 = sorted(patch.get_x() + np.array([0.0, patch.get_width()]))
        inside |= (t >= x0) & (t <= x1)
    # (a band runs on to the sample where y_p returns to the base: one sample a band)
    assert inside[yp > 0].all() and (inside & (yp <= 0)).sum() <= len(ax_p.patches)
    save(fig, tmp_path / "ped.png")
    _check_png(tmp_path / "ped.png")


def test_campbell_legend_leaves_the_plot_clear(tmp_path):
    """The Campbell diagram's legend sits outside the axes, so that no mode line of any rotor
    runs behind it."""
    from ensemble.figures.linear import campbell_figure
    from ensemble.model.assembly import RotorModel
    from ensemble.model.examples import uniform_beam
    from ensemble.model.modal import campbell

    model = RotorModel(uniform_beam(0.5, 0.02, 4))
    table = campbell(model.matrices(), np.linspace(0, 30000, 7), n_modes=4)
    fig = campbell_figure(table)
    fig.canvas.draw()
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent()
    assert not legend.overlaps(ax.get_window_extent())
    save(fig, tmp_path / "campbell.png")
    _check_png(tmp_path / "campbell.png")


def test_pick_variant_errors(run):
    with pytest.raises(ValueError, match="no variant"):
        waveforms.pick_variant(_speed(run), "looseness", 1.0)


@pytest.mark.parametrize("panels", [False, True])
def test_bifurcation(run, tmp_path, panels):
    v, p = _speed(run), run["poincare"]
    fig = bifurcation.bifurcation_figure(v, p, panels=panels)
    assert len(fig.axes) == (2 if panels else 1)
    assert all("(µm)" in ax.get_ylabel() for ax in fig.axes)
    assert "(-)" in fig.axes[-1].get_xlabel()
    n = sum(len(line.get_xdata()) for ax in fig.axes for line in ax.lines)
    assert n == len(p[p["variant_id"].isin(v["variant_id"])])  # every Poincare sample
    if not panels:
        assert fig.axes[0].get_legend() is not None
    shown = {t.get_text() for ax in fig.axes for t in ax.texts}
    assert {bifurcation.motion_abbreviation(m) for m in v["motion"]} <= shown
    save(fig, tmp_path / "bif.png")
    _check_png(tmp_path / "bif.png")


def test_bifurcation_marks_labels_that_are_not_robust(run):
    v, p = _speed(run).copy(), run["poincare"]
    v["label_robust"] = True
    v.loc[v.index[0], "label_robust"] = False
    fig = bifurcation.bifurcation_figure(v, p)
    shown = [t.get_text() for t in fig.axes[0].texts]
    assert shown.count(bifurcation.motion_abbreviation(v["motion"].iloc[0]) + "?") >= 1
    assert sum(t.endswith("?") for t in shown) == 1
    assert any("not robust" in t.get_text() for t in fig.texts)
    fig.clf()


def test_motion_categories():
    assert regime.motion_category("P7") == "P5-P12"
    assert regime.motion_category("P7", group_high=False) == "P7"
    assert regime.motion_category("chaotic") == "chaotic"
    assert regime.motion_category("odd") == "other"
    assert regime.motion_category(np.nan) is None
    labels = ["P1", "P2", "P3", "P4", *[f"P{n}" for n in range(5, 13)], "quasi-periodic",
              "chaotic", "transient", "diverged"]
    assert set(labels) <= set(regime.MOTION_COLOURS)


def _motion_legend(fig):
    leg = [a for a in fig.axes[0].get_children() if type(a).__name__ == "Legend"]
    motion = next(lg for lg in leg if lg.get_title().get_text() == "Motion")
    return [t.get_text().split(" (")[0] for t in motion.get_texts()], leg


def test_regime_map(run, tmp_path):
    v = run["variants"]
    grid = v[v["study"] == "grid"].copy()
    fig = regime.regime_map(grid, x="gamma", y="kappa")
    names, legends = _motion_legend(fig)
    present = {regime.motion_category(m) for m in grid["motion"]}
    assert set(names) == present and len(names) == len(present)
    ax = fig.axes[0]
    assert "(-)" in ax.get_xlabel() and "N/m" in ax.get_ylabel()
    if grid["rub_contact"].any():
        marks = " ".join(t.get_text() for lg in legends for t in lg.get_texts())
        assert "touches" in marks
    save(fig, tmp_path / "regime.png")
    _check_png(tmp_path / "regime.png")


def test_regime_map_missing_and_labels(run, tmp_path):
    grid = run["variants"].query("study == 'grid'").copy()
    grid["motion"] = ["P1", "P2", "P7", "chaotic", "quasi-periodic", "P1", "transient",
                      "diverged", "P1"]
    fig = regime.regime_map(grid.iloc[1:], group_high=False, contact_mark="dot")
    names, legends = _motion_legend(fig)
    assert names == ["P1", "P2", "P7", "quasi-periodic", "chaotic", "transient", "diverged"]
    marks = " ".join(t.get_text() for lg in legends for t in lg.get_texts())
    assert "not computed" in marks
    save(fig, tmp_path / "regime_missing.png")
    _check_png(tmp_path / "regime_missing.png")
    fig = regime.regime_map(grid.assign(delta_1=[1e-3, np.inf, 2.5e-4] * 3).iloc[:6],
                            x="delta_1", y="kappa")
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["0.25", "1", "∞"]
    with pytest.raises(ValueError, match="share"):
        regime.regime_map(pd.concat([grid, grid]))


def test_regime_map_marks_cells_that_are_not_robust(run, tmp_path):
    """label_robust false: the cell is greyed and cross-hatched, and the legend says why."""
    from matplotlib.collections import PatchCollection

    def squares(fig, hatch=None):  # the cells' hatched squares (one collection per kind)
        return [p for c in fig.axes[0].collections if isinstance(c, PatchCollection)
                and (hatch is None or c.get_hatch() == hatch) for p in c.get_paths()]

    grid = run["variants"].query("study == 'grid'").copy()
    plain = regime.regime_map(grid)
    assert not squares(plain, "xxx")
    grid["label_robust"] = [True, False, True, True, True, False, True, True, True]
    fig = regime.regime_map(grid)
    crossed = squares(fig, "xxx")
    assert len(crossed) == 2
    assert {tuple(p.vertices.min(axis=0)) for p in crossed} == {(0.5, -0.5), (1.5, 0.5)}
    assert len(squares(fig)) == len(squares(plain)) + 2
    marks = " ".join(t.get_text() for lg in _motion_legend(fig)[1] for t in lg.get_texts())
    assert "not robust" in marks
    save(fig, tmp_path / "regime_robust.png")
    _check_png(tmp_path / "regime_robust.png")


def test_write_index(run, tmp_path):
    v = run["variants"]
    figs = []
    for k, g in enumerate((0.5, 1.0)):
        name = f"cmp_{k}.png"
        save(waveforms.comparison_figure(_speed(run), run["histories"], g), tmp_path / name)
        figs.append((f"Rub against coupled, gamma = {g}", name, "Waveform, orbit, F_N, state."))
    sub = tmp_path / "sub"
    sub.mkdir()
    save(regime.regime_map(v[v["study"] == "grid"]), sub / "regime.png")
    figs.append(("Regime map", sub / "regime.png", "Coupled case <gamma, kappa>."))
    path = html.write_index(tmp_path, figs, v)
    text = path.read_text(encoding="utf-8")
    assert path.name == "index.html"
    for src in ('src="cmp_0.png"', 'src="cmp_1.png"', 'src="sub/regime.png"'):
        assert src in text
    assert "&lt;gamma, kappa&gt;" in text  # captions are escaped
    assert '<table id="variants">' in text and text.count("<tr>") == len(v) + 1
    for m in v["motion"].unique():
        assert m in text
    assert "<script" not in text


def _three_axis_table():
    """A synthetic gamma x kappa x delta_1 table (the figures only read labels)."""
    rows = []
    for d in (5e-5, 2e-4, np.inf):
        for g in (1.0, 2.0, 3.0, 4.0):
            for k in (0.0, 2.0, 4.0):
                m = "P1" if g < 2.5 else ("P2" if d < 1e-4 else "chaotic")
                rows.append(dict(case="coupled", gamma=g, kappa=k, delta_1=d, motion=m,
                                 rub_contact=g > 1.5, label_robust=not (g == 4.0 and k == 0)))
    return pd.DataFrame(rows)


def test_regime_small_multiples_share_axes_colours_and_legend(tmp_path):
    from ensemble.figures import facets

    v = _three_axis_table().iloc[:-1]  # one cell of the last panel missing
    fig = facets.regime_facets(v, "gamma", "kappa", "delta_1", case="coupled", ncols=2)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in shown] == [r"$\delta_1$ = 0.05 mm", r"$\delta_1$ = 0.2 mm",
                                               r"$\delta_1$ = ∞ (never reached)"]
    assert len({ax.get_xlim() for ax in shown}) == 1 and len({ax.get_ylim() for ax in shown}) == 1
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    for word in ("P1", "P2", "chaotic", "touches", "not robust", "not computed"):
        assert word in legend
    # Same label, same colour in every panel: the cell colours come from MOTION_COLOURS.
    colours = {tuple(np.round(c, 3)) for ax in shown for c in ax.collections[0].get_facecolors()}
    allowed = {tuple(np.round(to_rgba(regime.MOTION_COLOURS[c]), 3))
               for c in ("P1", "P2", "chaotic")}
    assert colours <= allowed
    save(fig, tmp_path / "facets.png")
    _check_png(tmp_path / "facets.png")


def test_regime_shares_against_the_third_axis(tmp_path):
    from ensemble.figures import facets

    v = _three_axis_table()
    t = facets.share_table(v, "delta_1", case="coupled")
    cats = [c for c in t.columns if c not in ("touches_stop", "not_robust", "n")]
    np.testing.assert_allclose(t[cats].sum(axis=1), 1.0)
    assert list(t.n) == [12, 12, 12] and np.isinf(t.index[-1])
    np.testing.assert_allclose(t.loc[5e-5, ["P1", "P2"]], [6 / 12, 6 / 12])
    np.testing.assert_allclose(t.loc[np.inf, ["P1", "chaotic"]], [0.5, 0.5])
    np.testing.assert_allclose(t.touches_stop, 9 / 12)
    np.testing.assert_allclose(t.not_robust, 1 / 12)
    fig = facets.regime_shares(v, "delta_1", case="coupled")
    ax = fig.axes[0]
    assert [x.get_text() for x in ax.get_xticklabels()] == ["0.05", "0.2", "∞"]
    assert "(mm)" in ax.get_xlabel() and "Share" in ax.get_ylabel()
    save(fig, tmp_path / "shares.png")
    _check_png(tmp_path / "shares.png")


def test_the_report_draws_small_multiples_when_the_regime_has_a_facet(tmp_path):
    import matplotlib.pyplot as plt

    from ensemble import report

    names = []

    def add(make, name, title, caption):  # (ensemble.report._FigureList's call)
        names.append(name)
        plt.close(make())

    report._regimes(_three_axis_table(), {"x": "gamma", "y": "kappa", "facet": "delta_1"},
                    ["coupled"], add)
    assert names == ["regime_coupled_gamma_kappa_by_delta_1.png",
                     "regime_shares_coupled_delta_1.png"]


def test_a_dense_regime_map_draws_runs_not_cells(tmp_path):
    """A 400 x 300 atlas (120 000 cells): the contact hatching is one rectangle per run of
    neighbouring cells in a row, the rub boundary one collection of its segments, and the
    axes carry a tick at their labelled cells only; the cells drawn are those of the table
    (a patch and a line per cell took minutes to draw at this size)."""
    from matplotlib.collections import LineCollection, PatchCollection

    nx, ny = 400, 300
    g, k = np.meshgrid(np.linspace(0.5, 6.0, nx), np.linspace(0.0, 8.0, ny))
    touch = (g > 3.0) | ((k > 6.0) & (g > 1.0))  # two runs in no row: one run a row
    v = pd.DataFrame({"case": "coupled", "gamma": g.ravel(), "kappa": k.ravel(),
                      "motion": np.where(g < 2.0, "P1", "P2").ravel(),
                      "rub_contact": touch.ravel(), "label_robust": True})
    fig = regime.regime_map(v, x="gamma", y="kappa", case="coupled")
    ax = fig.axes[0]
    hatched = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert len(hatched) == 1 and len(hatched[0].get_paths()) == ny  # one run per row
    covered = sum(p.get_extents().width for p in hatched[0].get_paths())
    assert covered == pytest.approx(touch.sum())  # every touching cell, no other
    (boundary,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    edges = (np.abs(np.diff(touch.astype(int), axis=1)).sum()
             + np.abs(np.diff(touch.astype(int), axis=0)).sum())
    assert len(boundary.get_segments()) == edges and not ax.lines
    assert len(ax.get_xticks()) <= 13 and len(ax.get_yticks()) <= 11
    save(fig, tmp_path / "dense.png")
    _check_png(tmp_path / "dense.png")


def test_a_dense_sweep_is_labelled_by_runs_of_equal_labels():
    """111 swept values (the crack's speed study): P1 over the whole range is one label, a
    P2 stretch in it gets its own, and no two labels stand closer than MIN_LABEL_SPACING
    of the range; a sparse sweep keeps a label per value."""
    gammas = np.round(np.arange(0.25, 0.8001, 0.005), 4)
    motion = np.where((gammas > 0.5) & (gammas < 0.6), "P2", "P1")
    v = pd.DataFrame({"variant_id": range(len(gammas)), "case": "crack", "gamma": gammas,
                      "motion": motion, "rub_node": 23, "pedestal_bearing_node": 26})
    p = pd.DataFrame({"variant_id": np.repeat(v["variant_id"], 2), "rev": np.tile([0, 1],
                      len(v)), "y23": 1e-5})
    fig = bifurcation.bifurcation_figure(v, p)
    texts = sorted(fig.axes[0].texts, key=lambda t: t.xy[0])
    assert [t.get_text() for t in texts] == ["P1", "P2", "P1"]
    xs = np.array([t.xy[0] for t in texts])
    assert np.diff(xs).min() >= bifurcation.MIN_LABEL_SPACING * (gammas[-1] - gammas[0])
    sparse = v.iloc[::20]
    fig = bifurcation.bifurcation_figure(sparse, p[p["variant_id"].isin(sparse["variant_id"])])
    assert len(fig.axes[0].texts) == len(sparse)
