"""Every figure: written to a file, and every axis that shows tick labels carries a label with a
unit in parentheses (its own, or that of an axis it shares), checked on the matplotlib Figure the
plot function returns. Plus what each figure promises: error bars where the title says 1-sigma,
separate EA and cA panels, no offset text, one length unit in ``simulate free``, extracted peaks
marked, heat-map numbers readable on their cells."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba

from beltid.io.types import FRF
from beltid.report.figures import relative_luminance
from beltid.result import FitResult, Table
from tests.conftest import CA_TRUE, EA_TRUE, MASS_KG, modal_of, synth_decay

UNIT = re.compile(r"\((?:1|[^()]*[A-Za-zµ°$\\][^()]*)\)")


def _labelled(axis) -> bool:
    return bool(UNIT.search(axis.get_label_text() or ""))


def _shows_ticks(axis) -> bool:
    return axis.get_visible() and any(t.get_visible() and t.get_text()
                                      for t in axis.get_ticklabels())


def unlabelled_axes(fig) -> list:
    """(axes title, 'x'|'y') of every axis with visible tick labels and no 'name (unit)' label,
    its own or a shared sibling's."""
    fig.canvas.draw()
    bad = []
    for ax in fig.axes:
        for which, axis, shared in (("x", ax.xaxis, ax.get_shared_x_axes()),
                                    ("y", ax.yaxis, ax.get_shared_y_axes())):
            if not _shows_ticks(axis):
                continue
            sibs = shared.get_siblings(ax)
            if not any(_labelled(getattr(s, f"{which}axis")) for s in sibs):
                bad.append((ax.get_title() or ax.get_label(), which, axis.get_label_text()))
    return bad


def offset_texts(fig) -> list:
    fig.canvas.draw()
    return [a.get_offset_text().get_text() for ax in fig.axes for a in (ax.xaxis, ax.yaxis)
            if a.get_offset_text().get_visible() and a.get_offset_text().get_text()]


def check_written(fig, path):
    assert path.stat().st_size > 10_000 and path.read_bytes()[:4] == b"\x89PNG"
    assert fig.axes, "no axes"
    assert unlabelled_axes(fig) == []


# ---------------------------------------------------------------------------- fit-longitudinal
def _longitudinal(with_decays: bool):
    from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal
    from beltid.signal.decay import fit_decay

    obs = []
    for i, L in enumerate((0.2, 0.3, 0.39)):
        w0, z = modal_of(EA_TRUE * (1 + 0.02 * i), CA_TRUE, MASS_KG, L)
        if with_decays:
            t, y = synth_decay(w0, z, noise=2e-5, seed=i, T=3.0, fs=500.0)
            ft = fit_decay(t, y, source=f"decay_{L}.csv")
            obs.append(SpecimenObs(f"decay_{L}.csv", L, MASS_KG, ft.omega0, ft.delta,
                                   ft.omega0_std, ft.delta_std, ft.cov_omega0_delta, ft))
        else:
            obs.append(SpecimenObs(f"modal.csv:{i + 2}", L, MASS_KG, w0, z))
    return fit_longitudinal(obs, 5, {})


@pytest.mark.parametrize("with_decays", [True, False], ids=["decays", "modal-table"])
def test_longitudinal_figure(with_decays, tmp_path):
    from beltid.report.plot_longitudinal import plot_longitudinal

    res = _longitudinal(with_decays)
    path = tmp_path / "lon.png"
    fig = plot_longitudinal(res, path)
    check_written(fig, path)
    # EA and cA in panels of their own (no twin axes), each against specimen length
    panels = {ax.get_ylabel().split(" ")[0]: ax for ax in fig.axes
              if ax.get_xlabel() == "specimen length (m)"}
    assert set(panels) == {"EA", "cA"} and panels["EA"] is not panels["cA"]
    assert panels["EA"].get_ylabel() == "EA (N/rib)" and panels["cA"].get_ylabel() == "cA (N s/rib)"
    for name, ax in panels.items():
        bars = [c for c in ax.collections if isinstance(c, LineCollection)]
        stds = np.array([g["parameters"][name].std for g in res.groups])
        if with_decays:  # decay fits give each specimen a 1-sigma: one error bar per specimen
            assert "1σ" in ax.get_title()
            assert len(bars) == 1 and len(bars[0].get_segments()) == 3
            seg = np.array([s[:, 1] for s in bars[0].get_segments()])
            np.testing.assert_allclose((seg[:, 1] - seg[:, 0]) / 2, stds, rtol=1e-9)
        else:  # a modal table gives none: no bars, and the figure does not claim any
            assert np.isnan(stds).all() and not bars and "1σ" not in ax.get_title()
            assert any("no uncertainty" in t.get_text() for t in ax.get_legend().get_texts())
    assert len(fig.axes) == (2 * 3 + 2 if with_decays else 2)


# ------------------------------------------------------------------------------------- fit-ei
def _ei_result():
    F = np.repeat([198.0, 297.0, 396.0, 495.0], 3)
    mode = np.tile([1, 2, 3], 4)
    model = 22.0 * mode * np.sqrt(F / 198.0)
    resid = np.linspace(-2.6, 2.6, F.size)  # from dark blue through white to dark red
    t = Table("frequency", {"tension_N": F, "mode": mode}, model + resid, model, "Hz",
              "frequency_Hz")
    return FitResult("fit-ei", "span", tables={"frequency": t})


def test_ei_figure_and_readable_heat_map(tmp_path):
    from beltid.report.plot_ei import plot_ei

    path = tmp_path / "ei.png"
    fig = plot_ei(_ei_result(), path)
    check_written(fig, path)
    heat = next(ax for ax in fig.axes if ax.images)
    im = heat.images[0]
    texts = heat.texts
    assert len(texts) == 12
    colours = set()
    for tx in texts:
        j, i = (int(round(v)) for v in tx.get_position())
        cell = im.cmap(im.norm(im.get_array()[i, j]))
        lt, lc = relative_luminance(tx.get_color()), relative_luminance(cell)
        contrast = (max(lt, lc) + 0.05) / (min(lt, lc) + 0.05)
        assert contrast >= 4.5, (tx.get_text(), tx.get_color(), cell)  # WCAG AA
        colours.add(to_rgba(tx.get_color()))
    assert len(colours) == 2  # black on the light cells, white on the dark ones


# --------------------------------------------------------------------------------- circle-fit
def test_circle_fit_figure_has_no_offset_text(tmp_path):
    from beltid.report.plot_frf import plot_circle_fits
    from beltid.signal.circle_fit import circle_fit
    from tests.signal.test_circle_fit import SPAN_396, hyst

    f = np.arange(20.0, 230.0, 0.1)
    frf = FRF(f, 1e-3 * hyst(f, SPAN_396), tension_N=396.0, sensor="quarter",
              coherence=np.ones_like(f))
    fits = circle_fit(frf)
    path = tmp_path / "cf.png"
    fig = plot_circle_fits(fits, path, frfs=[frf])
    check_written(fig, path)
    # the scale is in the axis labels, not in a '1e-3' text over the next row's title
    assert offset_texts(fig) == []
    nyq = [ax for ax in fig.axes if ax.get_xlabel().startswith("Re H")]
    assert len(nyq) == 3 and all(re.search(r"\((µ|m|n)?m/N\)", ax.get_xlabel()) for ax in nyq)
    # no two panels' title and tick/axis labels overlap
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = []
    for ax in fig.axes:
        boxes.append(ax.title.get_window_extent(r))
        boxes.append(ax.xaxis.label.get_window_extent(r))
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            if boxes[a].width and boxes[b].width:
                assert not boxes[a].overlaps(boxes[b])


# -------------------------------------------------------------------------------- frf, spectrum
def test_frf_figure(tmp_path):
    from beltid.report.plot_frf import plot_frf
    from tests.signal.test_circle_fit import SPAN_396, hyst

    f = np.arange(20.0, 300.0, 0.5)
    path = tmp_path / "frf.png"
    fig = plot_frf(FRF(f, hyst(f, SPAN_396), sensor="quarter", coherence=np.ones_like(f)), path)
    check_written(fig, path)


def test_spectrum_figure(tmp_path):
    from beltid.report.plot_spectrum import plot_spectrum, spectrum_figure
    from beltid.signal import extract_frequencies

    fs = 2000.0
    t = np.arange(int(2 * fs)) / fs
    y = sum(a * np.exp(-3 * t) * np.sin(2 * np.pi * fk * t) for fk, a in ((45.3, 1e-3), (90.5, 4e-4)))
    y = y + 1e-6 * np.random.default_rng(0).standard_normal(t.size)
    ex = extract_frequencies(t, {"mid": y})
    path = tmp_path / "sp.png"
    assert plot_spectrum(ex, path, title="198 N") == path
    check_written(spectrum_figure(ex, title="198 N"), path)


# ---------------------------------------------------------------------------------- simulate
@pytest.fixture(scope="module")
def simulated():
    from beltid import api

    return {sol: api.simulate(sol, model="span", elements=12, **kw) for sol, kw in
            (("static", {}), ("modes", {"n_modes": 4}), ("free", {"t_end": 0.25}),
             ("frf", {"lines": 120}))}


@pytest.mark.parametrize("solution", ["static", "modes", "free", "frf"])
def test_simulate_figures(simulated, solution, tmp_path):
    from beltid.report.plot_simulate import plot_simulate

    path = tmp_path / f"{solution}.png"
    fig = plot_simulate(simulated[solution], path)
    check_written(fig, path)


def test_simulate_free_one_length_unit_and_peaks_marked(simulated):
    from beltid.report.plot_simulate import plot_free

    res = simulated["free"]
    fig = plot_free(res)
    ax_t, ax_f = fig.axes[:2]
    unit_t = UNIT.search(ax_t.get_ylabel()).group(0)
    unit_f = UNIT.search(ax_f.get_ylabel()).group(0)
    assert unit_t == unit_f and unit_t.endswith("m)")
    # the plotted trace is the series in that unit
    k = {"(m)": 1.0, "(mm)": 1e-3, "(µm)": 1e-6, "(nm)": 1e-9}[unit_t]
    ch = next(c for c in res.series["free_response"] if c.startswith("disp_"))
    line = ax_t.get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), np.asarray(res.series["free_response"][ch]) / k)
    # a marker at every extracted frequency, labelled with its mode once
    tab = res.tables["frequencies"]
    f_ok = tab.measured[np.isfinite(tab.measured)]
    xs = np.concatenate([ln.get_xdata() for ln in ax_f.get_lines() if ln.get_marker() == "v"])
    np.testing.assert_allclose(np.sort(xs), np.sort(f_ok))
    notes = [t.get_text() for t in ax_f.texts]
    assert len(notes) == len(set(tab.keys["mode"][np.isfinite(tab.measured)]))
    assert all(re.match(r"\d+: [\d.]+ Hz", n) for n in notes)
