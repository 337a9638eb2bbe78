"""The figures of issue 25 are ready for a report: a page-sized canvas, every axis with tick
labels labelled with its unit, no text outside the canvas (tight bounding boxes of every visible
text inside it), no two texts on top of each other, every legend entry named, and what each
figure promises (one unit per panel in `history --plot`, heat-map numbers readable, a colour
scale of loss factors from 0, the drive's spans and pulleys named, no offset text)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.text import Text

import beltid
from beltid.cli.main import cli
from beltid.report.figures import relative_luminance
from beltid.store import list_runs, read_run
from tests.conftest import DATA, ROOT
from tests.report.test_figures import offset_texts, unlabelled_axes

EXAMPLES = DATA.parent / "examples"
MAX_WIDTH_IN, MAX_HEIGHT_IN = 11.5, 24.0


def _texts(fig):
    """(Text, tight window extent) of every visible, non-empty text of the figure."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    # tick labels of ticks outside an axis's view are kept visible but never drawn
    undrawn = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            drawn = {id(t) for t in axis._update_ticks()}
            for t in axis.get_major_ticks() + axis.get_minor_ticks():
                if id(t) not in drawn:
                    undrawn.update({id(t.label1), id(t.label2)})
    return [(t, t.get_window_extent(r)) for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip() and id(t) not in undrawn]


def check_ready(fig, *, overlaps=True):
    w, h = fig.get_size_inches()
    assert w <= MAX_WIDTH_IN and h <= MAX_HEIGHT_IN, (w, h)
    assert unlabelled_axes(fig) == []
    assert offset_texts(fig) == []
    canvas = fig.bbox
    texts = _texts(fig)
    clipped = [t.get_text() for t, bb in texts
               if bb.x0 < canvas.x0 - 1 or bb.y0 < canvas.y0 - 1 or bb.x1 > canvas.x1 + 1
               or bb.y1 > canvas.y1 + 1]
    assert clipped == [], f"text outside the canvas: {clipped}"
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            assert all(t.get_text().strip() for t in leg.get_texts()), "an unnamed legend entry"
    for leg in fig.legends:
        assert all(t.get_text().strip() for t in leg.get_texts())
    if overlaps and len(texts) > 1:
        # pairs whose boxes share more than 15 % of the smaller one (vectorised: figures with
        # hundreds of texts)
        B = np.array([[bb.x0, bb.y0, bb.x1, bb.y1] for _, bb in texts])
        w = np.clip(np.minimum(B[:, None, 2], B[None, :, 2]) - np.maximum(B[:, None, 0],
                                                                           B[None, :, 0]), 0, None)
        h = np.clip(np.minimum(B[:, None, 3], B[None, :, 3]) - np.maximum(B[:, None, 1],
                                                                           B[None, :, 1]), 0, None)
        area = (B[:, 2] - B[:, 0]) * (B[:, 3] - B[:, 1])
        share = w * h / np.maximum(np.minimum(area[:, None], area[None, :]), 1e-9)
        i, j = np.nonzero(np.triu(share > 0.15, 1))
        bad = [(texts[a][0].get_text(), texts[b][0].get_text()) for a, b in zip(i, j)]
        assert bad == [], f"texts on top of each other: {bad[:5]}"


def run(*args):
    r = CliRunner().invoke(cli, [str(a) for a in args])
    assert r.exit_code == 0, (r.output, r.exception)
    return r


@pytest.fixture(scope="module")
def mixed_store(tmp_path_factory):
    d = tmp_path_factory.mktemp("mixed")
    s = d / "mixed.h5"
    run("fit-longitudinal", DATA / "longitudinal_modal.csv", "--store", s)
    run("fit-longitudinal", DATA / "longitudinal_modal.csv", "--effect", "clamp-compliance",
        "--store", s)
    run("fit-ei", DATA / "span_frequencies.csv", "--model", "string", "--store", s)
    # a diagnosis that ends at a tie (1.9 s), not the published table's (8.5 s: unexplained, so
    # triples are searched too): the history only needs a stored diagnosis
    run("fit-ei", ROOT / "data" / "tie" / "span_frequencies.csv", "--model", "span", "--diagnose",
        "--store", s)
    run("fit-ei", DATA / "span_frequencies.csv", "--model", "span", "--set",
        "effects.tension-offset={dF_N=0.0}", "--store", s)
    run("fit-ei", DATA / "span_frequencies.csv", "--model", "span", "--effect", "end-restraint",
        "--store", s)
    run("fit-rayleigh", DATA / "span_damping.csv", "--model", "span", "--store", s)
    run("simulate", "modes", "--model", "span", "--elements", "8", "--store", s)
    return s


def test_history_of_a_mixed_store(mixed_store, tmp_path):
    from beltid.report.plot_history import plot_history

    runs = list_runs(mixed_store)
    diag = {r["run_id"]: read_run(mixed_store, r["run_id"])["attrs"]["result_json"]["diagnosis"]
            for r in runs if "diagnosis" in read_run(mixed_store, r["run_id"])["attrs"]
            .get("result_json", {})}
    assert diag, "the store should hold a --diagnose run"
    fig = plot_history(runs, tmp_path / "h.png", diag)
    check_ready(fig)
    units = {ax.get_ylabel() for ax in fig.axes}
    assert units == {"RMS residual (Hz)", "RMS residual (dimensionless)"}   # one unit a panel
    for ax in fig.axes:
        for line in ax.get_lines():
            lab = line.get_label()
            assert lab.startswith("_") or lab in ("fit-longitudinal", "fit-ei", "fit-rayleigh")
    ticks = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
    assert "2: +clamp-compliance" in ticks and "4: model span, -bending-stiffness" not in ticks
    assert any("not plotted: 1 run(s) without a residual (simulate)" in t.get_text()
               for t in fig.findobj(Text))
    assert (tmp_path / "h.png").stat().st_size > 10_000


def test_compare_heat_map_and_points(mixed_store, tmp_path):
    from beltid.report.plot_compare import plot_compare
    from beltid.report.stored_run import comparison

    runs = list_runs(mixed_store)
    ei = [r["run_id"] for r in runs if r["command"] == "fit-ei"]
    lon = [r["run_id"] for r in runs if r["command"] == "fit-longitudinal"]
    fig = plot_compare(comparison(read_run(mixed_store, ei[-2]), read_run(mixed_store, ei[-1])),
                       tmp_path / "c.png")
    check_ready(fig)
    for ax in fig.axes:
        if not ax.images:
            continue
        im = ax.images[0]
        for t in ax.texts:          # each cell number contrasts with its cell (WCAG >= 4.5)
            v = float(t.get_text())
            bg = relative_luminance(im.cmap(im.norm(v)))
            fg = relative_luminance(t.get_color())
            hi, lo = max(bg, fg), min(bg, fg)
            assert (hi + 0.05) / (lo + 0.05) >= 4.5, (t.get_text(), t.get_color())
    fig = plot_compare(comparison(read_run(mixed_store, lon[0]), read_run(mixed_store, lon[1])),
                       tmp_path / "p.png")
    check_ready(fig)
    ax = fig.axes[0]
    assert len(ax.get_legend().get_texts()) == 2          # A and B named
    assert all(t.get_text() for t in ax.get_xticklabels())  # each point named by its keys
    assert "0.2 m" in ax.get_xticklabels()[0].get_text()


def test_fit_frf_figure(tmp_path):
    from beltid.report.plot_fit_frf import plot_fit_frf

    sim = beltid.simulate("frf", model="span", elements=8, lines=300)
    r = beltid.fit_frf(sim.to_frame("frf"), model="span")
    fig = plot_fit_frf(r, tmp_path / "f.png")
    check_ready(fig)
    ax = fig.axes[0]
    model = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    measured = [ln for ln in ax.get_lines() if ln.get_marker() not in (None, "", "None")]
    assert model and measured
    assert min(m.get_zorder() for m in measured) > max(m.get_zorder() for m in model)


def test_fit_longitudinal_of_one_decay(tmp_path):
    from beltid.report.plot_longitudinal import plot_longitudinal
    from tests.conftest import CA_TRUE, EA_TRUE, MASS_KG, modal_of, synth_decay

    w0, z = modal_of(EA_TRUE, CA_TRUE, MASS_KG, 0.3)
    t, y = synth_decay(w0, z, noise=2e-5, seed=1, T=3.0, fs=500.0)
    p = tmp_path / "d.csv"
    np.savetxt(p, np.c_[t + 30783.13, y], delimiter=",", header="time_s,displacement_m",
               comments="", fmt="%.10g")
    r = beltid.fit_longitudinal(str(p), length_m=0.3, mass_kg=MASS_KG)
    fig = plot_longitudinal(r, tmp_path / "l.png")
    check_ready(fig)
    env = [ln for ln in fig.axes[0].get_lines() if "envelope" in ln.get_label()][0]
    e = np.asarray(env.get_ydata(), float)
    assert np.isnan(e[:5]).all() and np.isnan(e[-5:]).all()     # end effects left out
    assert np.nanmax(np.abs(e)) <= 1.1                          # no spike above the decay


def test_circle_fit_figure(tmp_path):
    from beltid.report.plot_frf import plot_circle_fits

    cf = beltid.circle_fit(beltid.frf(str(EXAMPLES / "shaker_396N.csv"), tension_N=396),
                           n_modes=2)
    fig = plot_circle_fits(cf.artifacts["fits"], tmp_path / "cf.png", frfs=cf.artifacts["frfs"])
    check_ready(fig)
    for ax in fig.axes:
        for coll in ax.collections:
            if hasattr(coll, "norm") and coll.get_array() is not None:
                assert coll.norm.vmin >= 0.0          # no colour for a negative loss factor
        for ln in ax.get_lines():
            if ln.get_label().startswith("pairs averaged"):
                assert ln.get_markersize() >= 4 and ln.get_markeredgewidth() >= 0.5


@pytest.mark.parametrize("model,elements", [("drive", 24), ("span", 8)])
def test_simulate_modes_names_spans_and_pulleys(model, elements, tmp_path):
    from beltid.report.plot_simulate import plot_modes

    r = beltid.simulate("modes", model=model, elements=elements, n_modes=4)
    fig = plot_modes(r, tmp_path / "m.png")
    check_ready(fig)
    names = {t.get_text() for ax in fig.axes for t in ax.findobj(Text)}
    if model == "drive":
        assert {"upper span", "right pulley", "lower span", "left pulley"} <= names
    else:
        assert any("pinned at both ends" in n for n in names)
